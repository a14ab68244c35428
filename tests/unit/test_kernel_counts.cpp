// The multiply-adds the exact, separable and snapped kernels report (Workspace::multiply_adds,
// synth --json's dp_phases) against a brute count of the same work on the 40 × 40 car park
// (experiments/carpark2d.toml, 9 inputs), phase 1 without policy steps: every sweep visits
// every input, so value_iteration's count is its sweeps times one sweep's brute count —
//  - exact: every entry of every input's row at every cell (each cell has a layer here),
//    one multiply-add per value vector (L·A);
//  - separable: per input, its 1-D factors at every cell and coordinate (stage 0), and the
//    coordinates after the first once per stage group (shared stages);
//  - snapped: per stage d, every (target t, source x) pair with |x − t| ≤ h_d inside the
//    axis, times the lines before d and the lanes after it;
// and the same count with 1 and 2 threads.
#include <gtest/gtest.h>

#include <cstdlib>
#include <vector>

#include "common/spec/problem.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "support/test_support.hpp"

namespace mlsr {
namespace {

Synthesis car_park(AbstractionMethod method, int threads) {
  Problem p = load_problem(test::source_path("experiments/carpark2d.toml"));
  p.abstraction_method = method;
  SynthesisOptions options;
  options.policy_steps = false;
  options.threads = threads;
  return synthesize(p, options);
}

double exact_sweep(const Abstraction& a, int K) {
  double terms = 0.0;
  for (const TransitionMatrix& P : a.transitions)
    for (Eigen::Index cell = 0; cell < P.outerSize(); ++cell)
      for (TransitionMatrix::InnerIterator it(P, cell); it; ++it) terms += 1.0;
  return terms * K;
}

double separable_sweep(const SeparableAbstraction& s, const Grid& grid, int K) {
  const int n = s.state_dim;
  std::vector<char> group_seen(static_cast<size_t>(s.num_stage_groups), 0);
  double total = 0.0;
  for (int u = 0; u < s.num_inputs(); ++u) {
    const auto g = static_cast<size_t>(s.stage_group[static_cast<size_t>(u)]);
    const bool later = !s.share_stages || !group_seen[g];
    group_seen[g] = 1;
    for (std::int64_t cell = 0; cell < grid.num_cells; ++cell)
      for (int d = 0; d < (later ? n : 1); ++d) {
        const std::int64_t k = (cell / grid.strides[static_cast<size_t>(d)]) % grid.cells[static_cast<size_t>(d)];
        total += s.count[static_cast<size_t>(s.row_base[static_cast<size_t>(u * n + d)] + k)] * static_cast<double>(K);
      }
  }
  return total;
}

double snapped_sweep(const SnappedAbstraction& s, int K) {
  double total = 0.0, inner = K;
  for (int d = s.state_dim - 1; d >= 0; --d) {
    double outer = 1.0;
    for (int e = 0; e < d; ++e) outer *= s.cells[static_cast<size_t>(e)];
    const int h = s.halo[static_cast<size_t>(d)];
    double pairs = 0.0;
    for (int e = 0; e < s.extended_cells[static_cast<size_t>(d)]; ++e)
      for (int x = 0; x < s.cells[static_cast<size_t>(d)]; ++x)
        if (std::abs(x - (s.extended_first[static_cast<size_t>(d)] + e)) <= h) pairs += 1.0;
    total += pairs * outer * inner;
    inner *= s.extended_cells[static_cast<size_t>(d)];
  }
  return total;
}

TEST(KernelCounts, ExactSeparableAndSnappedCountWhatABruteCountOfTheirWorkGives) {
  for (AbstractionMethod method : {AbstractionMethod::exact, AbstractionMethod::separable, AbstractionMethod::snapped}) {
    const Synthesis s = car_park(method, 2);
    ASSERT_EQ(s.choice.method, method);
    const int K = s.layers.num_layers * s.dfa.num_active();
    double per_sweep = 0.0;
    if (method == AbstractionMethod::exact) per_sweep = exact_sweep(std::get<Abstraction>(s.abstraction), K);
    if (method == AbstractionMethod::separable)
      per_sweep = separable_sweep(std::get<SeparableAbstraction>(s.abstraction), s.grid, K);
    if (method == AbstractionMethod::snapped) per_sweep = snapped_sweep(std::get<SnappedAbstraction>(s.abstraction), K);
    const DpPhaseCost& phase1 = s.dp.value_iteration_cost;
    ASSERT_GT(phase1.sweeps, 0);
    EXPECT_GT(per_sweep, 0.0);
    EXPECT_EQ(phase1.multiply_adds, static_cast<double>(phase1.sweeps) * per_sweep)
        << static_cast<int>(method) << ": " << phase1.sweeps << " sweeps";
    EXPECT_GE(s.dp.upper_check_cost.multiply_adds, 0.0) << "the interval check counts too";
    const Synthesis one = car_park(method, 1);
    EXPECT_EQ(one.dp.value_iteration_cost.multiply_adds, phase1.multiply_adds) << "independent of the thread count";
    EXPECT_EQ(one.dp.upper_check_cost.multiply_adds, s.dp.upper_check_cost.multiply_adds);
  }
}

}  // namespace
}  // namespace mlsr
