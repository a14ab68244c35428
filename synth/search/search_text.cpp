// format and epsilon_list. See search_text.hpp.
#include "synth/search/search_text.hpp"

#include <sstream>

namespace mlsr::layer_search {

std::string format(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

std::string epsilon_list(const std::vector<double>& epsilon) {
  std::string s = "(";
  for (size_t i = 0; i < epsilon.size(); ++i) s += (i ? ", " : "") + format(epsilon[i]);
  return s + ")";
}

}  // namespace mlsr::layer_search
