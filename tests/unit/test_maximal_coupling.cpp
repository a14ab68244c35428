// The maximal coupling of N(0, I) and N(γ, I) (verify/maximal_coupling.hpp, SPEC §8):
// both marginals are right (Kolmogorov–Smirnov and moments), and the coupling holds
// with probability 1 − TV = 2Φ(−‖γ‖/2) within Monte-Carlo error, in 1-D and 2-D.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "verify/maximal_coupling.hpp"
#include "verify/random_stream.hpp"

namespace mlsr {
namespace {

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Kolmogorov–Smirnov distance of the sample to N(mean, 1).
double ks_distance(std::vector<double> v, double mean) {
  std::sort(v.begin(), v.end());
  const auto n = static_cast<double>(v.size());
  double d = 0.0;
  for (size_t k = 0; k < v.size(); ++k) {
    const double f = normal_cdf(v[k] - mean);
    d = std::max({d, f - static_cast<double>(k) / n, static_cast<double>(k + 1) / n - f});
  }
  return d;
}

struct Moments {
  double mean = 0, variance = 0;
};
Moments moments(const std::vector<double>& v) {
  Moments m;
  for (double x : v) m.mean += x;
  m.mean /= static_cast<double>(v.size());
  for (double x : v) m.variance += (x - m.mean) * (x - m.mean);
  m.variance /= static_cast<double>(v.size() - 1);
  return m;
}

constexpr int samples = 200000;
// KS critical value at α = 1e-3: 1.95/√n. Mean: 4.5 standard errors; variance: 4.5·√(2/n).
const double ks_limit = 1.95 / std::sqrt(samples);
const double mean_limit = 4.5 / std::sqrt(samples);
const double variance_limit = 4.5 * std::sqrt(2.0 / samples);

void check_coupling(const std::vector<double>& gamma, std::uint64_t seed) {
  const size_t p = gamma.size();
  double g2 = 0.0;
  for (double g : gamma) g2 += g * g;
  const double g = std::sqrt(g2);
  RandomEngine rng(seed);
  std::vector<double> w(p), wg(p);
  // Components of w and ŵ_γ along e = γ/‖γ‖ and, in 2-D, along e⊥.
  std::vector<double> w_along, w_across, wg_along, wg_across;
  std::int64_t coincide = 0;
  double cross = 0.0;  // Σ (ŵ_γ − γ)_1 (ŵ_γ − γ)_2 in 2-D
  for (int s = 0; s < samples; ++s) {
    draw_standard_normal(w, rng);
    const bool coupled = draw_maximal_coupling(w, gamma, wg, rng);
    ASSERT_EQ(coupled, w == wg) << "the flag must say whether ŵ_γ = w";
    coincide += coupled;
    const double e0 = g > 0 ? gamma[0] / g : 1.0, e1 = p == 2 ? (g > 0 ? gamma[1] / g : 0.0) : 0.0;
    w_along.push_back(w[0] * e0 + (p == 2 ? w[1] * e1 : 0.0));
    wg_along.push_back(wg[0] * e0 + (p == 2 ? wg[1] * e1 : 0.0));
    if (p == 2) {
      w_across.push_back(-w[0] * e1 + w[1] * e0);
      wg_across.push_back(-wg[0] * e1 + wg[1] * e0);
      cross += (wg[0] - gamma[0]) * (wg[1] - gamma[1]);
    }
  }
  SCOPED_TRACE("‖γ‖ = " + std::to_string(g) + ", p = " + std::to_string(p));
  // w ~ N(0, I): along γ mean 0; ŵ_γ ~ N(γ, I): along γ mean ‖γ‖, across mean 0.
  EXPECT_LT(ks_distance(w_along, 0.0), ks_limit);
  EXPECT_LT(ks_distance(wg_along, g), ks_limit);
  const Moments mw = moments(w_along), mg = moments(wg_along);
  EXPECT_NEAR(mw.mean, 0.0, mean_limit);
  EXPECT_NEAR(mw.variance, 1.0, variance_limit);
  EXPECT_NEAR(mg.mean, g, mean_limit);
  EXPECT_NEAR(mg.variance, 1.0, variance_limit);
  if (p == 2) {
    EXPECT_LT(ks_distance(w_across, 0.0), ks_limit);
    EXPECT_LT(ks_distance(wg_across, 0.0), ks_limit);
    const Moments ma = moments(wg_across);
    EXPECT_NEAR(ma.mean, 0.0, mean_limit);
    EXPECT_NEAR(ma.variance, 1.0, variance_limit);
    EXPECT_NEAR(cross / samples, 0.0, mean_limit);  // components of ŵ uncorrelated
  }
  // P(ŵ_γ = w) = 2Φ(−‖γ‖/2) within 4.5 binomial standard errors.
  const double expected = coupling_probability(g);
  EXPECT_NEAR(expected, 2.0 * normal_cdf(-g / 2.0), 1e-15);
  const double rate = static_cast<double>(coincide) / samples;
  EXPECT_NEAR(rate, expected, 4.5 * std::sqrt(std::max(expected * (1 - expected), 1e-12) / samples) + 1e-12);
}

TEST(MaximalCoupling, ZeroShiftAlwaysCouples) { check_coupling({0.0}, 1); }
TEST(MaximalCoupling, OneDimensionalSmallShift) { check_coupling({0.1}, 2); }
TEST(MaximalCoupling, OneDimensionalUnitShift) { check_coupling({-1.0}, 3); }
TEST(MaximalCoupling, OneDimensionalLargeShift) { check_coupling({2.5}, 4); }
TEST(MaximalCoupling, TwoDimensionalShift) { check_coupling({0.3, -0.4}, 5); }
TEST(MaximalCoupling, TwoDimensionalLargeShift) { check_coupling({1.2, 0.9}, 6); }

TEST(MaximalCoupling, CouplingProbabilityIsOneMinusTotalVariation) {
  EXPECT_DOUBLE_EQ(coupling_probability(0.0), 1.0);
  // δ_12 of the car park: r = 2 idf((1 − δ)/2)… δ = 0.12 ↔ r ≈ 0.30194.
  EXPECT_NEAR(1.0 - coupling_probability(0.3019384), 0.12, 1e-6);
  EXPECT_LT(coupling_probability(10.0), 1e-6);
}

TEST(RandomStream, StreamsAreReproducibleAndDistinct) {
  RandomEngine a = stream_engine(1, 2, 3), b = stream_engine(1, 2, 3);
  EXPECT_EQ(a(), b());
  EXPECT_NE(stream_engine(1, 2, 3)(), stream_engine(1, 3, 2)());
  EXPECT_NE(stream_engine(1, 2, 3)(), stream_engine(2, 2, 3)());
  EXPECT_NE(stream_engine(1, 0, 1)(), stream_engine(1, 1, 0)());
}

}  // namespace
}  // namespace mlsr
