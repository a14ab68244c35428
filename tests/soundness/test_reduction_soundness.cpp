// Soundness of the reduced-order relation (SPEC §12): a policy synthesised on the 1-D
// reduced model of the 7-D building (experiments/benchmarks/bas7d_reduced.toml) is verified by Monte Carlo on the FULL 4-D model with the full
// controller chain (interface, x_r driven by the realised noise, maximal coupling on the
// reduced noise): every bound below its Clopper–Pearson upper limit at ≥ 5 initial states
// with informative bounds, R_r's exit rate not significantly above δ_r, no exit of R_r with
// the truncated noise inside G, no clamped input in relation, and the grid pairs sound.
// Power: the same policy with ε_r shrunk is flagged.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

Problem small_bas7d() {
  Problem p = load_problem(test::source_path("experiments/benchmarks/bas7d_reduced.toml"));
  const Eigen::VectorXd equilibrium = *p.initial_state;
  p.verify.initial_states.clear();
  for (const double a : {19.8, 19.9, 19.95, 20.0, 20.05, 20.1, 20.2}) {
    Eigen::VectorXd x0 = equilibrium;
    x0(0) = a;
    p.verify.initial_states.push_back(x0);
  }
  return p;
}

VerifyOptions options() {
  VerifyOptions o;
  o.samples = 2000;
  o.horizon = 20;
  o.seed = 20240602;
  o.confidence = 0.99;
  o.threads = 2;
  return o;
}

TEST(ReductionSoundness, ReducedPolicyHoldsOnTheFullModel) {
  const auto started = std::chrono::steady_clock::now();
  const PolicyTable t = make_policy_table(synthesize(small_bas7d()));
  ASSERT_TRUE(t.reduction.has_value());
  const VerifyResult r = verify_policy(t, options());
  std::printf("bas7d reduced (400 cells): ε_r = %.4f, δ_r = %.2g; %zu states, %.2f s in all\n",
              t.reduction->relation.epsilon, t.reduction->relation.delta, r.states.size(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
  int informative = 0;
  for (const auto& s : r.states) {
    std::printf("  x0_1 = %.2f: bound %.4f, empirical %.4f [%.4f, %.4f]%s\n", s.x0(0), s.lower_bound, s.empirical, s.interval.low, s.interval.high, s.pass ? "" : " VIOLATED");
    EXPECT_TRUE(s.pass);
    informative += s.lower_bound > 0.2;
  }
  std::printf("  R_r: %lld exits of %lld steps (δ_r %.2g), %lld with the truncation holding, %lld clamped, max ratio %.4f\n",
              static_cast<long long>(r.exits.reduction_exits), static_cast<long long>(r.exits.reduction_steps),
              r.reduction_delta, static_cast<long long>(r.exits.reduction_truncated_exits),
              static_cast<long long>(r.exits.reduction_clamped), r.exits.reduction_max_ratio);
  EXPECT_GE(informative, 5) << "the check must not be vacuous";
  EXPECT_TRUE(r.reduced);
  EXPECT_TRUE(r.reduction_exit_pass);
  EXPECT_TRUE(r.reduction_sound);
  EXPECT_GT(r.exits.reduction_steps, 10000);
  EXPECT_GT(r.exits.reduction_max_ratio, 0.02);  // the relation is exercised
  test::expect_sound_verification(t, r, "bas7d_reduced");
}

TEST(ReductionSoundness, ShrunkEpsilonIsFlagged) {
  PolicyTable t = make_policy_table(synthesize(small_bas7d()));
  // Below the largest ratio ‖e⁺‖_{D_r}/ε_r the sound run reaches (≈ 0.08): invariance is false.
  t.reduction->relation.epsilon *= 0.02;
  const VerifyResult r = verify_policy(t, options());
  std::printf("ε_r × 0.02: %lld exits with the truncation holding\n",
              static_cast<long long>(r.exits.reduction_truncated_exits));
  EXPECT_GT(r.exits.reduction_truncated_exits, 0);
  EXPECT_FALSE(r.pass);
}

// The same with R_r a box (SPEC §15, [reduction] shape = "box"; synth/relation/reduced_relation_box.hpp):
// verified on the full 7-D model with the exit, truncated-exit and clamp counts, and its power.
TEST(ReductionSoundness, BoxReducedPolicyHoldsOnTheFullModel) {
  Problem p = small_bas7d();
  p.reduction->shape = RelationShape::box;
  const PolicyTable t = make_policy_table(synthesize(p));
  ASSERT_TRUE(t.reduction.has_value());
  ASSERT_EQ(t.reduction->relation.set.shape, RelationShape::box);
  const VerifyResult r = verify_policy(t, options());
  std::printf("bas7d reduced, box R_r: ε_r = %.3g, δ_r = %.2g, w_r(1) = %.4f\n", t.reduction->relation.epsilon,
              t.reduction->relation.delta, t.reduction->relation.set.box(0));
  int informative = 0;
  for (const auto& s : r.states) {
    std::printf("  x0_1 = %.2f: bound %.4f, empirical %.4f [%.4f, %.4f]%s\n", s.x0(0), s.lower_bound, s.empirical,
                s.interval.low, s.interval.high, s.pass ? "" : " VIOLATED");
    EXPECT_TRUE(s.pass);
    informative += s.lower_bound > 0.2;
  }
  std::printf("  R_r: %lld exits of %lld steps, %lld with the truncation holding, %lld clamped, %lld input violations, "
              "max ratio %.4f\n",
              static_cast<long long>(r.exits.reduction_exits), static_cast<long long>(r.exits.reduction_steps),
              static_cast<long long>(r.exits.reduction_truncated_exits),
              static_cast<long long>(r.exits.reduction_clamped), static_cast<long long>(r.exits.input_violations),
              r.exits.reduction_max_ratio);
  EXPECT_GE(informative, 5) << "the check must not be vacuous";
  EXPECT_TRUE(r.reduction_exit_pass);
  EXPECT_TRUE(r.reduction_sound);
  EXPECT_EQ(r.exits.reduction_truncated_exits, 0);
  EXPECT_EQ(r.exits.reduction_clamped, 0);
  EXPECT_EQ(r.exits.input_violations, 0);
  EXPECT_GT(r.exits.reduction_steps, 10000);
  EXPECT_GT(r.exits.reduction_max_ratio, 0.02);  // the relation is exercised
  test::expect_sound_verification(t, r, "bas7d_reduced (box R_r)");

  // Power: the box shrunk below what the run reaches is flagged.
  PolicyTable shrunk = t;
  shrunk.reduction->relation.epsilon *= 0.5 * r.exits.reduction_max_ratio;
  const VerifyResult b = verify_policy(shrunk, options());
  std::printf("  box × %.3g: %lld exits with the truncation holding\n", 0.5 * r.exits.reduction_max_ratio,
              static_cast<long long>(b.exits.reduction_truncated_exits));
  EXPECT_GT(b.exits.reduction_truncated_exits, 0);
  EXPECT_FALSE(b.pass);
}

}  // namespace
}  // namespace mlsr
