// Steps to acceptance (issue #28, docs/verify-format.md): per initial state, the number
// of steps until the DFA accepted, over the runs that were accepted.
//
// Input: the step counts of the accepted runs of one initial state (any order; a run that
// starts accepting has 0 steps). Output: their count, mean and a quantile table with
// quantiles[k] = the nearest-rank k-th percentile, k = 0 … 100: the smallest count c such
// that at least ⌈k·n/100⌉ of the n counts are ≤ c (k = 0: the smallest count). p50 and p95
// are quantiles[50] and quantiles[95]. With no accepted run: count 0, mean NaN, quantiles −1.
// The result depends only on the multiset of counts, so it is the same for every thread and
// process count when the counts are.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace mlsr {

inline constexpr int steps_quantile_count = 101;  // percentiles 0, 1, …, 100

struct StepsToAccept {
  std::int64_t count = 0;  // accepted runs
  double mean = 0.0;       // NaN when count = 0
  std::array<std::int32_t, steps_quantile_count> quantiles{};  // −1 when count = 0
  std::int32_t p50() const { return quantiles[50]; }
  std::int32_t p95() const { return quantiles[95]; }
};

// counts is sorted in place.
StepsToAccept steps_to_accept(std::vector<std::int32_t>& counts);

}  // namespace mlsr
