// Accurate Gaussian probabilities for cell masses (SPEC §3).
//
// normal_cdf(x) = Φ(x). normal_interval_mass(a, b) = Φ(b) − Φ(a) for a ≤ b,
// computed on the side of the tail (via erfc) so that tiny masses far from the
// mean keep their relative accuracy instead of cancelling to 0 or noise.
// Each result is within a few ulps of 1 of the exact value (absolute error
// ≤ 4·2⁻⁵³), which rounding_slack (rounding_slack.hpp) accounts for.
#pragma once

#include <cmath>

namespace mlsr {

inline double normal_cdf(double x) { return 0.5 * std::erfc(-x * M_SQRT1_2); }
inline double normal_upper_tail(double x) { return 0.5 * std::erfc(x * M_SQRT1_2); }

inline double normal_interval_mass(double a, double b) {
  if (a >= 0.0) return normal_upper_tail(a) - normal_upper_tail(b);
  if (b <= 0.0) return normal_cdf(b) - normal_cdf(a);
  return 1.0 - normal_cdf(a) - normal_upper_tail(b);
}

// x with Φ(x) = 1 − p for p in (0, 0.5]: the quantile beyond which one tail
// holds mass p.
double normal_tail_quantile(double p);

}  // namespace mlsr
