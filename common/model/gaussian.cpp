#include "common/model/gaussian.hpp"

#include <boost/math/special_functions/erf.hpp>

namespace mlsr {

double normal_tail_quantile(double p) {
  if (p <= 0.0) return 40.0;  // beyond any representable tail
  if (p >= 0.5) return 0.0;
  return M_SQRT2 * boost::math::erfc_inv(2.0 * p);
}

}  // namespace mlsr
