// Soundness of the separable mode in 2-D, where its shared stages and (with
// separable_threshold = "scaled") its scaled axis threshold apply (in 1-D,
// test_mode_soundness.cpp's carpark1d case, neither does), under both thresholds: the
// policy is synthesised in-process with method = "separable" and verified by Monte Carlo
// on the real system with the maximal coupling (2,000 samples per initial state): every
// bound lies below the Clopper–Pearson upper limit, exit rates are not significantly above
// δ_ij, and no exit happens under a holding coupling.
#include <gtest/gtest.h>

#include <cstdio>
#include <ostream>
#include <string>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

struct SeparableCase {
  const char* name;
  const char* file;  // under experiments/
  int cells;         // per axis, 0: the file's grid
  int every;         // every k-th cell centre
  SeparableThreshold threshold;
};

// ctest's log names the case (GetParam() = its name), not the struct's raw bytes.
void PrintTo(const SeparableCase& c, std::ostream* os) { *os << c.name; }

class SeparableSoundness : public ::testing::TestWithParam<SeparableCase> {};

TEST_P(SeparableSoundness, BoundsAndExitRatesHoldOnTheRealSystem) {
  const SeparableCase& c = GetParam();
  Problem p = load_problem(test::source_path(std::string("experiments/") + c.file));
  p.abstraction_method = AbstractionMethod::separable;
  p.separable_threshold = c.threshold;
  if (c.cells > 0) p.cells.assign(p.cells.size(), c.cells);
  const Synthesis s = synthesize(p);
  ASSERT_EQ(s.choice.method, AbstractionMethod::separable);
  // The 2-D structure is really used: shared stages, and the scaled threshold above the tolerance.
  if (c.threshold == SeparableThreshold::scaled) {
    ASSERT_GT(s.separable().axis_tolerance[0], p.truncation_tolerance);
  } else {
    ASSERT_EQ(s.separable().axis_tolerance[0], p.truncation_tolerance);
  }
  ASSERT_LT(s.separable().num_stage_groups, s.separable().num_inputs());
  const PolicyTable t = make_policy_table(s);
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(c.every, 20261218, 1000));
  // Bounds strictly between 0 and 1: the check has something to refute.
  const auto [informative, max_informative] = test::expect_states_pass(r, c.name);
  std::printf("%s: %zu states, %d informative (max bound %.4f), %.2f s verification: %s\n", c.name, r.states.size(),
              informative, max_informative, r.seconds, r.pass ? "PASS" : "FAIL");
  EXPECT_GE(informative, 5) << "the check must not be vacuous";
  EXPECT_GT(max_informative, 0.2);
  test::expect_sound_verification(t, r, c.name);
}

INSTANTIATE_TEST_SUITE_P(Separable2D, SeparableSoundness,
                         ::testing::Values(SeparableCase{"package_delivery_200", "package_delivery_400.toml", 200, 800,
                                                         SeparableThreshold::tolerance},
                                           SeparableCase{"carpark2d", "carpark2d.toml", 0, 36, SeparableThreshold::tolerance},
                                           SeparableCase{"package_delivery_200_scaled", "package_delivery_400.toml", 200,
                                                         800, SeparableThreshold::scaled},
                                           SeparableCase{"carpark2d_scaled", "carpark2d.toml", 0, 36, SeparableThreshold::scaled}),
                         [](const ::testing::TestParamInfo<SeparableCase>& test) { return std::string(test.param.name); });

}  // namespace
}  // namespace mlsr
