// Soundness of the combinations of grid relations and interfaces with [reduction] (issue 24,
// SPEC §12, §15) on the FULL model, by Monte Carlo with the whole controller chain (the grid
// controller's applied input u_r = û + K (x_r − x̂), the reduction's interface u = u_r + Q x_r +
// K_r e, x_r driven by the realised noise, the maximal coupling on the reduced noise): a box grid
// layer with a box R_r, and an optimised grid gain (ellipsoid and box layer) with a box R_r, on the
// toy of support/coupled3d_problem.hpp (combination_problem: bounds 0.82–0.89 at x0). Every bound below its
// Clopper–Pearson upper limit, the grid pairs' exit rates not significantly above δ_ij, R_r's
// not above δ_r, no R_r exit with the truncated noise inside G, no applied input clamped while
// both relations held (input_violations = 0). Power: the same policy with ε_r shrunk is flagged,
// and so is a grid gain far beyond its margin (input violations).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/spec/problem.hpp"
#include "support/coupled3d_problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

// combination_problem (support/coupled3d_problem.hpp) with R_r a box and layer ε = `epsilon`.
PolicyTable combination_policy(double epsilon, const std::string& tables) {
  return make_policy_table(synthesize(parse_problem(test::combination_problem("shape = \"box\"", epsilon, tables))));
}

// The problem's three initial states (verify.initial_states), 2000 runs each, horizon 200.
VerifyOptions options() { return test::soundness_verify_options(1, 20261222, 200); }

void expect_sound(const PolicyTable& t, const VerifyResult& r, const std::string& name) {
  std::printf("%s: ε_r = %.4f, δ_r = %.3g, δ_11 = %.3g; R_r %lld exits of %lld steps (%lld with the truncation "
              "holding), %lld clamped in relation, %lld input violations, %lld clamped in all, max ratio %.3f\n",
              name.c_str(), t.reduction->relation.epsilon, t.reduction->relation.delta, t.reduction->grid_delta(0, 0),
              static_cast<long long>(r.exits.reduction_exits), static_cast<long long>(r.exits.reduction_steps),
              static_cast<long long>(r.exits.reduction_truncated_exits),
              static_cast<long long>(r.exits.reduction_clamped), static_cast<long long>(r.exits.input_violations),
              static_cast<long long>(r.exits.inputs_clamped), r.exits.reduction_max_ratio);
  for (const auto& s : r.states)
    std::printf("  x0 = (%.2f, %.2f, %.2f): bound %.4f, empirical %.4f [%.4f, %.4f]\n", s.x0(0), s.x0(1), s.x0(2),
                s.lower_bound, s.empirical, s.interval.low, s.interval.high);
  const test::InformativeBounds b = test::expect_states_pass(r, name);
  EXPECT_GE(b.count, 1) << name << ": the check must not be vacuous";
  EXPECT_GT(b.max_bound, 0.5) << name;
  EXPECT_TRUE(r.reduced);
  EXPECT_TRUE(r.reduction_exit_pass) << name;
  EXPECT_TRUE(r.reduction_sound) << name;
  EXPECT_TRUE(r.inputs_sound) << name;
  EXPECT_EQ(r.exits.reduction_truncated_exits, 0) << name;
  EXPECT_EQ(r.exits.reduction_clamped, 0) << name;
  EXPECT_EQ(r.exits.input_violations, 0) << name;
  EXPECT_GT(r.exits.reduction_steps, 10000) << name;
  EXPECT_GT(r.exits.reduction_max_ratio, 0.05) << name;  // R_r is exercised
  test::expect_sound_verification(t, r, name);
  std::int64_t steps = 0;
  for (const auto s : r.exits.steps) steps += s;
  EXPECT_GT(steps, 10000) << name << ": the grid relation is exercised";

  // Power: R_r shrunk below what the runs reach is flagged.
  PolicyTable shrunk = t;
  shrunk.reduction->relation.epsilon *= 0.5 * r.exits.reduction_max_ratio;
  const VerifyResult f = verify_policy(shrunk, options());
  EXPECT_GT(f.exits.reduction_truncated_exits, 0) << name;
  EXPECT_FALSE(f.pass) << name;
}

TEST(ReductionCombinationSoundness, BoxGridLayerWithBoxReduction) {
  const PolicyTable t = combination_policy(0.6, "[similarity]\nshape = \"box\"\n");
  ASSERT_EQ(t.set.shape, RelationShape::box);
  ASSERT_EQ(t.reduction->relation.set.shape, RelationShape::box);
  expect_sound(t, verify_policy(t, options()), "coupled3d, grid box × R_r box");
}

TEST(ReductionCombinationSoundness, OptimisedGridGainWithBoxReduction) {
  for (const char* grid_shape : {"ellipsoid", "box"}) {
    const PolicyTable t = combination_policy(0.5, std::string("[similarity]\nshape = \"") + grid_shape +
                                                      "\"\n[interface]\nfeedback = \"optimised\"\nmargin = [0.2]\n");
    ASSERT_EQ(t.K.size(), 1u);
    EXPECT_GT(t.K[0].cwiseAbs().maxCoeff(), 0.0) << grid_shape << ": the grid gain is used";
    expect_sound(t, verify_policy(t, options()), std::string("coupled3d, grid ") + grid_shape + " with K × R_r box");
    // Power: a grid gain far beyond its margin drives u = u_r + Q x_r + K_r e out of U while both
    // relations hold: input violations, and the verification fails.
    PolicyTable loud = t;
    loud.K[0] *= 40.0;
    const VerifyResult v = verify_policy(loud, options());
    std::printf("  K × 40: %lld input violations, %lld clamped\n", static_cast<long long>(v.exits.input_violations),
                static_cast<long long>(v.exits.inputs_clamped));
    EXPECT_GT(v.exits.input_violations, 0) << grid_shape;
    EXPECT_FALSE(v.inputs_sound) << grid_shape;
    EXPECT_FALSE(v.pass) << grid_shape;
  }
}

}  // namespace
}  // namespace mlsr
