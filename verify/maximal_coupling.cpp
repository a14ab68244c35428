#include "verify/maximal_coupling.hpp"

#include <cmath>

#include <boost/random/normal_distribution.hpp>
#include <boost/random/uniform_01.hpp>

#include "common/core/error.hpp"

namespace mlsr {

void draw_standard_normal(std::span<double> out, RandomEngine& rng) {
  boost::random::normal_distribution<double> normal;
  for (double& v : out) v = normal(rng);
}

double draw_uniform01(RandomEngine& rng) {
  // 53 random bits: exactly representable, in [0, 1).
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

bool draw_maximal_coupling(std::span<const double> w, std::span<const double> gamma,
                           std::span<double> w_gamma, RandomEngine& rng) {
  const std::size_t p = w.size();
  double g2 = 0.0, gw = 0.0;
  for (std::size_t k = 0; k < p; ++k) {
    g2 += gamma[k] * gamma[k];
    gw += gamma[k] * w[k];
  }
  // Keep w with probability min(1, φ(w − γ)/φ(w)) = min(1, exp(γᵀw − ‖γ‖²/2)).
  const double log_ratio = gw - 0.5 * g2;
  if (log_ratio >= 0.0 || draw_uniform01(rng) < std::exp(log_ratio)) {
    for (std::size_t k = 0; k < p; ++k) w_gamma[k] = w[k];
    return true;
  }
  // Residual ∝ (φ(v − γ) − φ(v))⁺. Here ‖γ‖ > 0 (γ = 0 always keeps w).
  const double g = std::sqrt(g2);
  boost::random::normal_distribution<double> normal;
  double t = 0.0;  // coordinate of v along e = γ/‖γ‖; v ~ N(γ, I) has t ~ N(‖γ‖, 1)
  for (;;) {
    t = g + normal(rng);
    // Accept with probability 1 − min(1, φ(v)/φ(v − γ)) = 1 − min(1, exp(‖γ‖²/2 − ‖γ‖ t)).
    const double log_back = 0.5 * g2 - g * t;
    if (log_back < 0.0 && draw_uniform01(rng) >= std::exp(log_back)) break;
  }
  // Orthogonal part: the orthogonal projection of an independent N(0, I) draw.
  if (p == 1) {
    w_gamma[0] = gamma[0] >= 0.0 ? t : -t;
    return false;
  }
  double ez = 0.0;
  for (std::size_t k = 0; k < p; ++k) {
    w_gamma[k] = normal(rng);
    ez += gamma[k] * w_gamma[k];
  }
  ez /= g;
  for (std::size_t k = 0; k < p; ++k) w_gamma[k] += (t - ez) * gamma[k] / g;
  return false;
}

double coupling_probability(double gamma_norm) {
  ensure(gamma_norm >= 0.0, "coupling_probability: negative norm");
  // 2 Φ(−r/2) = erfc(r / (2√2)).
  return std::erfc(gamma_norm / (2.0 * std::sqrt(2.0)));
}

}  // namespace mlsr
