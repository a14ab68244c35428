// Issue #37 on the real system: a 2-D problem with a box relation and the optimised feedback
// interface (δ = 0, so waiting costs only the cost floor), where the stored policy's bound on
// "eventually" is 0.99 while its runs hover for thousands of steps. The verifier's runs of
// 1000 steps are judged against the stored policy's bound within 1000 steps: every state
// passes, and from (2.625, −4.875) that bound is the honest ≤ 0.01 beside the 0.99 on
// "eventually". Power: the same runs judged against the bound on "eventually" (the runs one
// step shorter than the policy's horizon, so the bound within it does not apply) fail.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/spec/problem.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

const char* hovering_problem = R"toml(
[model]
A = [[1.007, -0.063], [-0.162, 0.641]]
B = [[1.0, 0.0], [0.0, 1.0]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.22, 0.0], [0.0, 0.22]]
[state_space]
lower = [-8.0, -8.0]
upper = [8.0, 8.0]
cells = [64, 64]
[inputs]
lower = [-1.5, -1.5]
upper = [1.5, 1.5]
points = [7, 7]
[spec]
formula = "!b U (a & X c)"
[spec.regions.a]
lower = [-5.415, 0.446]
upper = [-2.425, 3.271]
[spec.regions.b]
lower = [-0.5, -2.475]
upper = [2.989, 0.484]
[spec.regions.c]
lower = [-4.669, -3.739]
upper = [-2.744, -0.313]
[[layers]]
epsilon = 0.334
[[layers]]
epsilon = 0.202
[similarity]
shape = "box"
[interface]
feedback = "optimised"
margin = [0.6, 0.6]
[synthesis]
initial_state = [2.625, -4.875]
)toml";

TEST(PolicyBound, HoveringPolicyIsJudgedByItsBoundWithinTheHorizonAndPasses) {
  const PolicyTable t = make_policy_table(synthesize(parse_problem(hovering_problem, "hovering.toml")));
  ASSERT_EQ(t.horizon, 1000);
  const InitialDecision d = initial_decision(t, *t.initial_state);
  std::printf("hovering: bound %.6f eventually, %.6f within %lld steps (%lld sweeps)\n", d.lower_bound, d.horizon_bound,
              static_cast<long long>(t.horizon), static_cast<long long>(t.horizon_sweeps));
  EXPECT_GT(d.lower_bound, 0.99);
  EXPECT_LT(d.horizon_bound, 0.01);
  VerifyOptions o = test::soundness_verify_options(90, 20261225, 1000);
  o.samples = 1500;
  const VerifyResult r = verify_policy(t, o);
  EXPECT_EQ(r.checked_horizon, 1000);
  const test::InformativeBounds b = test::expect_states_pass(r, "hovering");
  EXPECT_GT(b.count, 10);
  test::expect_sound_verification(t, r, "hovering");
  EXPECT_TRUE(r.inputs_sound);
  int judged_within = 0;
  for (const auto& s : r.states) {
    EXPECT_LE(s.checked_bound, s.lower_bound) << s.x0.transpose();
    judged_within += s.checked_bound < s.lower_bound - 0.5 ? 1 : 0;
  }
  EXPECT_GT(judged_within, 3) << "no state where the horizon matters: the test shows nothing";

  // Power: the same runs, one step short of the policy's horizon, are judged against the bound
  // on "eventually", which no run of 999 steps reaches.
  o.horizon = 999;
  const VerifyResult eventually = verify_policy(t, o);
  EXPECT_EQ(eventually.checked_horizon, 0);
  EXPECT_FALSE(eventually.states_pass);
}

}  // namespace
}  // namespace mlsr
