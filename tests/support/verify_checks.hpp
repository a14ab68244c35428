// Shared expectations on a verification result (SPEC §8), for the soundness suites:
// the run passed, the measured exit rate of every layer pair is not significantly above
// its δ_ij (lower confidence limit ≤ δ_ij), and no exit happened under a holding coupling;
// and the suites' common Monte-Carlo settings and per-state check.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <string>

#include "common/files/policy_table.hpp"
#include "verify/verifier.hpp"

namespace mlsr::test {

inline void expect_sound_verification(const PolicyTable& t, const VerifyResult& r, const std::string& context) {
  EXPECT_TRUE(r.exits_pass) << context;
  EXPECT_TRUE(r.coupling_sound) << context;
  EXPECT_TRUE(r.pass) << context;
  const int L = t.num_layers();
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) {
      const auto k = static_cast<size_t>(i * L + j);
      EXPECT_LE(r.exit_ci_low(i, j), t.delta(i, j)) << context << ": exit rate " << i + 1 << "→" << j + 1;
      // A pair with δ_ij = 1 (no relation found) promises nothing (the verifier's rule too).
      if (r.delta(i, j) < 1.0) {
        EXPECT_EQ(r.exits.coupled_exits[k], 0) << context << ": exit under a holding coupling " << i + 1 << "→" << j + 1;
      }
    }
}

// The soundness suites' verification: 2000 samples per state, 99 % confidence, 2 threads.
inline VerifyOptions soundness_verify_options(std::int64_t every, std::uint64_t seed, int horizon) {
  VerifyOptions o;
  o.samples = 2000;
  o.every = every;
  o.seed = seed;
  o.horizon = horizon;
  o.confidence = 0.99;
  o.threads = 2;
  return o;
}

// Every state's bound is within its confidence interval's upper limit. Returns how many
// bounds lie strictly between 0 and 1 (the ones the check could refute) and the largest.
struct InformativeBounds {
  int count = 0;
  double max_bound = 0.0;
};
inline InformativeBounds expect_states_pass(const VerifyResult& r, const std::string& context) {
  InformativeBounds b;
  for (const auto& st : r.states) {
    EXPECT_TRUE(st.pass) << context << ": bound " << st.checked_bound << " (within " << r.checked_horizon
                         << " steps; 0: eventually) > upper confidence limit " << st.interval.high << " (empirical "
                         << st.empirical << ")";
    if (st.lower_bound > 0.0 && st.lower_bound < 1.0) {
      ++b.count;
      b.max_bound = std::max(b.max_bound, st.lower_bound);
    }
  }
  return b;
}

}  // namespace mlsr::test
