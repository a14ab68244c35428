// Confidence statistics of the verifier (SPEC §8).
//
// - clopper_pearson(k, n, α): the exact two-sided binomial interval [low, high] of level
//   1 − α for k successes in n trials (Beta quantiles, boost/math); n = 0 gives [0, 1].
//   Guarantee: P(p ∈ [low, high]) ≥ 1 − α for every true p.
// - bonferroni_alpha(confidence, tests): α per test, (1 − confidence) / tests, so that
//   all `tests` intervals hold simultaneously with probability ≥ confidence.
// - bound_consistent: a lower bound b passes iff b ≤ high (not significantly above the
//   true probability); exit_rate_consistent: an exit rate passes iff low ≤ δ (not
//   significantly above the promised δ).
#pragma once

#include <cstdint>

namespace mlsr {

struct BinomialInterval {
  double low = 0.0, high = 1.0;
};

BinomialInterval clopper_pearson(std::int64_t successes, std::int64_t trials, double alpha);
double bonferroni_alpha(double confidence, std::int64_t tests);

inline bool bound_consistent(double lower_bound, const BinomialInterval& i) { return lower_bound <= i.high; }
inline bool exit_rate_consistent(double delta, const BinomialInterval& i) { return i.low <= delta; }

}  // namespace mlsr
