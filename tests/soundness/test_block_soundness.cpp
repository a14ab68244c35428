// Soundness of the block mode: a policy synthesised with method = "block" on a 3-D system
// whose A couples (x1, x2) and leaves x3 on its own (blocks {x1, x2} {x3}), with the LMIs'
// δ (deviation box [−g/2, g/2]), verified by Monte Carlo on the real system with the
// maximal coupling (2,000 samples per initial state): every bound lies below the
// Clopper–Pearson upper limit (Bonferroni), exit rates are not significantly above δ_ij,
// and no exit happens under a holding coupling.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

Problem coupled_3d_two_blocks() {
  return parse_problem(R"(name = "blocks3d"
[model]
A = [[0.8, 0.25, 0.0], [-0.15, 0.75, 0.0], [0.0, 0.0, 0.7]]
B = [[0.6, 0.0], [0.1, 0.5], [0.0, 0.3]]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
Bw = [[0.5, 0.0, 0.0], [0.0, 0.4, 0.0], [0.0, 0.0, 0.4]]
offset = [0.05, 0.0, 0.0]
[state_space]
lower = [-3.0, -2.0, -2.0]
upper = [3.0, 2.5, 2.0]
cells = [24, 18, 10]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [3, 3]
[abstraction]
tolerance = 1e-9
method = "block"
[spec]
formula = "!b U a"
[spec.regions.a]
lower = [0.0, -2.0, -1.0]
upper = [3.0, 1.0, 1.0]
[spec.regions.b]
lower = [-1.0, 1.2, -2.0]
upper = [0.5, 2.5, 2.0]
[[layers]]
epsilon = 0.8
[[layers]]
epsilon = 0.4
)",
                       "blocks3d.toml");
}

TEST(BlockSoundness, BoundsAndExitRatesHoldOnTheRealSystem) {
  const Problem p = coupled_3d_two_blocks();
  const Synthesis s = synthesize(p);
  ASSERT_EQ(s.choice.method, AbstractionMethod::block);
  ASSERT_EQ(s.block().num_blocks(), 2);
  const PolicyTable t = make_policy_table(s);
  EXPECT_EQ(t.abstraction_method, "block");
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(97, 20261220, 1000));
  const auto [informative, max_informative] = test::expect_states_pass(r, "blocks3d");
  std::printf("blocks3d (%s): %zu states, %d informative (max bound %.4f), %.2f s verification: %s\n",
              s.choice.reason.c_str(), r.states.size(), informative, max_informative, r.seconds,
              r.pass ? "PASS" : "FAIL");
  EXPECT_GE(informative, 5) << "the check must not be vacuous";
  EXPECT_GT(max_informative, 0.2);
  test::expect_sound_verification(t, r, "blocks3d");
}

}  // namespace
}  // namespace mlsr
