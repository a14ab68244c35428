// The numbers of the layer search's messages and of the tuned problem's comment line.
//
// format: v with six significant digits (std::ostream's default notation);
// epsilon_list: "(ε_1, ε_2, …)" of such numbers.
#pragma once

#include <string>
#include <vector>

namespace mlsr::layer_search {

std::string format(double v);
std::string epsilon_list(const std::vector<double>& epsilon);

}  // namespace mlsr::layer_search
