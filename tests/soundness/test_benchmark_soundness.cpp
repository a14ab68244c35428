// Soundness on the field's benchmark problems (experiments/benchmarks/, full-size runs in
// experiments/benchmarks.sh): each runnable benchmark on a small grid of its own box,
// synthesised in-process with its file's model, specification, layers and abstraction
// method, then verified by Monte Carlo on the real system with the maximal coupling (2,000
// samples per initial state, a spread of cell centres): every bound lies below its
// Clopper–Pearson upper limit (Bonferroni), exit rates are not significantly above δ_ij,
// and no exit happens under a holding coupling. At least 5 bounds are strictly between 0
// and 1, so the check cannot pass vacuously.
#include <gtest/gtest.h>

#include <cstdio>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

struct BenchmarkCase {
  const char* name;  // experiments/benchmarks/<name>.toml
  std::vector<int> cells;
  std::vector<double> lower, upper;  // grid box; empty: the file's
  std::vector<double> epsilon;       // layers' ε; empty: the file's
  int every;                         // every k-th cell centre is verified
  double min_best_bound;             // the largest informative bound must exceed this
};

// ctest's log names the case (GetParam() = its name), not the struct's raw bytes.
void PrintTo(const BenchmarkCase& c, std::ostream* os) { *os << c.name; }

class BenchmarkSoundness : public ::testing::TestWithParam<BenchmarkCase> {};

TEST_P(BenchmarkSoundness, BoundsAndExitRatesHoldOnTheRealSystem) {
  const BenchmarkCase& c = GetParam();
  Problem p = load_problem(test::source_path(std::string("experiments/benchmarks/") + c.name + ".toml"));
  ASSERT_EQ(p.cells.size(), c.cells.size());
  p.cells = c.cells;
  if (!c.lower.empty()) {
    p.state_space.lower = Eigen::Map<const Eigen::VectorXd>(c.lower.data(), static_cast<Eigen::Index>(c.lower.size()));
    p.state_space.upper = Eigen::Map<const Eigen::VectorXd>(c.upper.data(), static_cast<Eigen::Index>(c.upper.size()));
  }
  if (!c.epsilon.empty()) {
    ASSERT_EQ(p.layers.size(), c.epsilon.size());
    for (size_t i = 0; i < c.epsilon.size(); ++i) p.layers[i].epsilon = c.epsilon[i];
  }
  p.verify.initial_states.clear();  // cell centres, every c.every-th
  const Synthesis s = synthesize(p);
  const PolicyTable t = make_policy_table(s);
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(c.every, 20261215, p.verify.horizon));
  // Bounds strictly between 0 and 1: the check has something to refute.
  const auto [informative, max_informative] = test::expect_states_pass(r, c.name);
  std::printf("%s (%lld cells, %s): %zu states, %d informative (max bound %.4f), synthesis %.2f s, verification %.2f s: %s\n",
              c.name, static_cast<long long>(s.grid.num_cells), s.choice.reason.c_str(), r.states.size(), informative,
              max_informative, s.seconds.total, r.seconds, r.pass ? "PASS" : "FAIL");
  EXPECT_GE(informative, 5) << c.name << ": the check must not be vacuous";
  EXPECT_GT(max_informative, c.min_best_bound) << c.name;
  test::expect_sound_verification(t, r, c.name);
}

INSTANTIATE_TEST_SUITE_P(
    Field, BenchmarkSoundness,
    // Small grids: boxes shrunk around where the specification lives (leaving the box is a
    // failure, so this only lowers bounds) so that cells stay fine at a CI-sized count, and
    // ε scaled up with the cells where the file's ε would be infeasible on the coarse grid
    // (package delivery: ε = 0.075 needs cells ≪ 0.075; its pair would get δ = 1). The
    // bi-layered package delivery is left to the script: on a CI-sized grid its bounds are
    // those of the single layer (≤ 0.16 on 80², 1 minute of synthesis).
    ::testing::Values(
        BenchmarkCase{"bas4d", {40, 40, 10, 10}, {19.3, 19.3, 29.5, 29.5}, {20.7, 20.7, 36.5, 36.5}, {0.3}, 211, 0.2},
        BenchmarkCase{"integrator_chain_2", {100, 100}, {}, {}, {}, 97, 0.2},
        BenchmarkCase{"integrator_chain_3", {56, 56, 56}, {}, {}, {}, 499, 0.05},
        BenchmarkCase{"syscore_carpark2d", {40, 40}, {}, {}, {}, 29, 0.2},
        BenchmarkCase{"syscore_carpark2d_bilayer", {40, 40}, {}, {}, {}, 29, 0.2},
        BenchmarkCase{"syscore_package_delivery", {80, 80}, {}, {}, {0.3}, 5, 0.05},
        // ARCH-COMP25's readings (noise as variances): the building's bounds are low on any
        // grid (0.146 at x0 on the file's 640,000 cells), so the bar is what 12,800 cells give.
        BenchmarkCase{"arch25_cs1", {20, 20, 8, 8}, {}, {}, {0.12}, 97, 0.05},
        BenchmarkCase{"arch25_package_delivery", {80, 80}, {}, {}, {0.3}, 41, 0.05}),
    [](const ::testing::TestParamInfo<BenchmarkCase>& param_info) { return std::string(param_info.param.name); });

}  // namespace
}  // namespace mlsr
