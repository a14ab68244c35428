// Soundness of the fast abstraction modes and of Gauss–Seidel: each policy is
// synthesised in-process with the mode forced and verified by Monte Carlo on the real
// system with the maximal coupling (2,000 samples per initial state): every bound lies
// below the Clopper–Pearson upper limit (Bonferroni), exit rates are not significantly
// above δ_ij, and no exit happens under a holding coupling. For the snapped mode this
// checks the whole chain: its kernel, its deviation box [−g, g] in the LMIs, and the
// verifier's snapped x̂⁺.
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

struct ModeCase {
  const char* name;
  const char* file;  // under experiments/, or "" for the coupled 2-D problem below
  AbstractionMethod method;
  bool gauss_seidel;
  int every;  // every k-th cell centre
};

// A coupled 2-D system (A not diagonal): only exact and snapped apply.
Problem coupled_2d() {
  return parse_problem(R"(name = "coupled2d"
[model]
A = [[0.8, 0.25], [-0.15, 0.75]]
B = [[0.6, 0.0], [0.1, 0.5]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.5, 0.0], [0.0, 0.4]]
offset = [0.05, 0.0]
[state_space]
lower = [-3.0, -2.0]
upper = [3.0, 2.5]
cells = [48, 36]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [3, 3]
[abstraction]
tolerance = 1e-9
[spec]
formula = "!b U a"
[spec.regions.a]
lower = [0.0, -2.0]
upper = [3.0, 1.0]
[spec.regions.b]
lower = [-1.0, 1.2]
upper = [0.5, 2.5]
[[layers]]
epsilon = 0.8
[[layers]]
epsilon = 0.4
)",
                       "coupled2d.toml");
}

// ctest's log names the case (GetParam() = its name), not the struct's raw bytes.
void PrintTo(const ModeCase& c, std::ostream* os) { *os << c.name; }

class ModeSoundness : public ::testing::TestWithParam<ModeCase> {};

TEST_P(ModeSoundness, BoundsAndExitRatesHoldOnTheRealSystem) {
  const ModeCase& c = GetParam();
  Problem p = *c.file ? load_problem(test::source_path(std::string("experiments/") + c.file)) : coupled_2d();
  p.abstraction_method = c.method;
  p.gauss_seidel = c.gauss_seidel;
  const Synthesis s = synthesize(p);
  ASSERT_EQ(s.choice.method, c.method);
  const PolicyTable t = make_policy_table(s);
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(c.every, 20261215, 1000));
  // Bounds strictly between 0 and 1: the check has something to refute.
  const auto [informative, max_informative] = test::expect_states_pass(r, c.name);
  std::printf("%s (%s): %zu states, %d informative (max bound %.4f), %.2f s verification: %s\n", c.name,
              s.choice.reason.c_str(), r.states.size(), informative, max_informative, r.seconds,
              r.pass ? "PASS" : "FAIL");
  EXPECT_GE(informative, 5) << "the check must not be vacuous";
  EXPECT_GT(max_informative, 0.2);
  test::expect_sound_verification(t, r, c.name);
}

INSTANTIATE_TEST_SUITE_P(
    Modes, ModeSoundness,
    ::testing::Values(ModeCase{"carpark1d_separable", "carpark1d.toml", AbstractionMethod::separable, false, 4},
                      ModeCase{"carpark1d_snapped", "carpark1d_layer2.toml", AbstractionMethod::snapped, false, 4},
                      ModeCase{"carpark1d_gauss_seidel", "carpark1d.toml", AbstractionMethod::exact, true, 4},
                      ModeCase{"coupled2d_snapped", "", AbstractionMethod::snapped, false, 36},
                      ModeCase{"coupled2d_exact_gauss_seidel", "", AbstractionMethod::exact, true, 36},
                      ModeCase{"carpark2d_200_snapped", "carpark2d_200.toml", AbstractionMethod::snapped, false, 800}),
    [](const ::testing::TestParamInfo<ModeCase>& test) { return std::string(test.param.name); });

}  // namespace
}  // namespace mlsr
