// Shared expectations on a verification result (SPEC §8), for the soundness suites:
// the run passed, the measured exit rate of every layer pair is not significantly above
// its δ_ij (lower confidence limit ≤ δ_ij), and no exit happened under a holding coupling.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "common/policy_table.hpp"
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
      EXPECT_EQ(r.exits.coupled_exits[k], 0) << context << ": exit under a holding coupling " << i + 1 << "→" << j + 1;
    }
}

}  // namespace mlsr::test
