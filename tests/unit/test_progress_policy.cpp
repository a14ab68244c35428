// The progress optimisation after the bound (issue #28; synth/progress_policy.hpp, docs/solver.md
// "Steps to acceptance"): on a 1-D chain with a fast and a slow optimal action the fast one is
// taken (every abstraction mode); progress_slack = 0 is today's policy bit for bit; the
// re-evaluated bound equals an independent dense evaluation of the stored policy, is never above
// the unrestricted optimum (dense, and the interval check's upper values) and its drop is within
// what η allows; the policy file and `mlsr query` carry the expected steps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>
#include <omp.h>

#include "common/abstraction/abstraction.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/model/slab_partition.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "support/test_support.hpp"
#include "synth/progress_policy.hpp"
#include "synth/robust_dp.hpp"
#include "synth/synthesis.hpp"

namespace mlsr {
namespace {

// A chain on [0, 10] (20 cells of 0.5) towards p1 = [8, 10]; input 0 moves by 0.5 (slow), input
// 1 by 1.0 (fast); the noise (σ = 0.05) and X keep both safe: either reaches p1 with probability
// 1 up to ~1e-15, so both are optimal within any η ≥ 1e-12. (A = 1 has no invariant relation:
// the chain's synthesis is assembled by manual_synthesis with δ = 0.)
std::string chain_text(double slack, const std::string& method = "exact") {
  std::ostringstream s;
  s << "[model]\nA = [[1.0]]\nB = [[1.0]]\nC = [[1.0]]\nBw = [[0.05]]\n"
    << "[state_space]\nlower = [0.0]\nupper = [10.0]\ncells = [20]\n"
    << "[inputs]\nlower = [0.5]\nupper = [1.0]\npoints = [2]\n"
    << "[abstraction]\ntolerance = 1e-12\nmethod = \"" << method << "\"\n"
    << "[spec]\nformula = \"F p1\"\n[spec.regions.p1]\nlower = [8.0]\nupper = [10.0]\n"
    << "[[layers]]\nepsilon = 0.01\n"
    << "[synthesis]\ntolerance = 1e-10\nprogress_slack = " << slack << "\ninitial_state = [0.25]\n";
  return s.str();
}

// The synthesis's stages by hand with a given δ (no similarity quantification: the chain's A = 1
// and the random problems' coarse cells have no invariant relation), the bound's DP with the
// synthesis's settings, and with slack > 0 the progress optimisation of the synthesis itself.
// The exact rows are kept beside the synthesis's own abstraction: the dense checks read them in every mode.
struct ManualSynthesis : Synthesis {
  Abstraction exact_rows;
};

ManualSynthesis manual_synthesis(const std::string& text, const Eigen::MatrixXd& delta, double slack) {
  ManualSynthesis s;
  s.problem = s.grid_problem = parse_problem(text);
  s.model = make_linear_model(s.problem.model);
  s.grid = make_grid(s.problem, s.model);
  s.inputs = make_input_points(s.problem.input_space, s.problem.input_points);
  s.choice.method = s.problem.abstraction_method == AbstractionMethod::automatic ? AbstractionMethod::exact
                                                                                  : s.problem.abstraction_method;
  const double tol = s.problem.truncation_tolerance;
  const std::int64_t limit = std::int64_t{1} << 32;
  // The dense checks below read the exact rows (in every mode).
  s.exact_rows = build_abstraction(s.model, s.grid, s.inputs, tol, limit);
  if (s.choice.method == AbstractionMethod::separable) s.abstraction = build_separable_abstraction(s.model, s.grid, s.inputs, tol, limit);
  else if (s.choice.method == AbstractionMethod::snapped) s.abstraction = build_snapped_abstraction(s.model, s.grid, s.inputs, tol, limit);
  else s.abstraction = s.exact_rows;
  s.dfa = problem_dfa(s.problem);
  s.layers = make_layer_structure(s.problem, s.model, s.grid, s.dfa);
  const Eigen::MatrixXd outputs = s.grid.centers() * s.model.C.transpose();
  for (const auto& layer : s.problem.layers) s.successors.push_back(epsilon_successors(s.dfa, outputs, layer.epsilon, s.problem.regions));
  s.delta = delta;
  RobustDpSettings dp;
  dp.tolerance = s.problem.synthesis_tolerance;
  dp.max_iterations = s.problem.max_iterations;
  dp.row_cells = slab_row_cells(s.grid.cells);
  s.dp = solve_robust_dp(s, s.layers, dp);
  if (slack > 0.0) apply_progress_optimisation(s, dp, slack);
  return s;
}

Eigen::MatrixXd no_delta() { return Eigen::MatrixXd::Zero(1, 1); }

// Independent robust evaluation on the exact abstraction (plain loops, cost δ_ij alone, from
// V ≡ 0 to 1e-14): of the fixed policy (input, next_layer), or with optimise = true the optimum
// over all (u, j) — the least fixed points of T_δ^μ and T_δ.
std::vector<double> dense_value(const ManualSynthesis& s, const std::vector<std::int32_t>& input,
                                const std::vector<std::int32_t>& next_layer, bool optimise) {
  const RobustDpResult& r = s.dp;
  const int L = r.num_layers, Q = r.num_states, M = s.exact_rows.num_inputs();
  const std::int64_t N = r.num_cells;
  std::vector<double> V(r.value.size(), 0.0);
  for (size_t k = 0; k < V.size(); ++k)
    if (input[k] < 0) V[k] = s.dfa.accepting[static_cast<size_t>(k / static_cast<size_t>(N) % static_cast<size_t>(Q))] ? 1.0 : 0.0;
  std::vector<double> next = V;
  auto v_at = [&](std::int64_t cell, int q, int j) {
    if (s.dfa.accepting[static_cast<size_t>(q)]) return 1.0;
    if (s.dfa.sink[static_cast<size_t>(q)]) return 0.0;
    double best = 0.0;
    for (int k = 0; k <= j; ++k)
      if (s.layers.present(k, cell, q)) best = std::max(best, V[static_cast<size_t>(r.index(k, q, cell))]);
    return best;
  };
  auto candidate = [&](int i, int q, std::int64_t c, int u, int j) {
    double sum = 0.0;
    for (TransitionMatrix::InnerIterator it(s.exact_rows.transitions[static_cast<size_t>(u)], c); it; ++it) {
      const auto next_states = s.successors[static_cast<size_t>(j)].at(it.col(), q);
      double worst = next_states.empty() ? 0.0 : 1.0;
      for (std::int32_t q2 : next_states) worst = std::min(worst, v_at(it.col(), q2, j));
      sum += it.value() * worst;
    }
    return std::clamp(sum - s.delta(i, j), 0.0, 1.0);
  };
  for (int sweep = 0; sweep < 1000000; ++sweep) {
    double change = 0.0;
    for (int i = 0; i < L; ++i)
      for (int q = 0; q < Q; ++q)
        for (std::int64_t c = 0; c < N; ++c) {
          const auto k = static_cast<size_t>(r.index(i, q, c));
          if (input[k] < 0) continue;
          double v = 0.0;
          if (!optimise) {
            v = candidate(i, q, c, input[k], next_layer[k]);
          } else {
            for (int u = 0; u < M; ++u)
              for (int j = 0; j < L; ++j) {
                if (s.layers.switching == SwitchingMode::fixed && j != s.layers.fixed_next[static_cast<size_t>(i)][static_cast<size_t>(c)]) continue;
                v = std::max(v, candidate(i, q, c, u, j));
              }
          }
          next[k] = v;
          change = std::max(change, std::abs(next[k] - V[k]));
        }
    std::swap(V, next);
    if (change < 1e-14) break;
  }
  return V;
}

// The expected steps of a fixed policy on the chain (one layer, "F p1": one active state, every
// successor of the cells below p1 is that state), by plain iteration from 0.
std::vector<double> chain_steps(const Abstraction& abs, const std::vector<std::int32_t>& input, std::int64_t N,
                                const std::vector<std::uint8_t>& active_cell) {
  std::vector<double> S(static_cast<size_t>(N), 0.0), next = S;
  for (int sweep = 0; sweep < 100000; ++sweep) {
    double change = 0.0;
    for (std::int64_t c = 0; c < N; ++c) {
      if (!active_cell[static_cast<size_t>(c)]) continue;
      double sum = 1.0;
      for (TransitionMatrix::InnerIterator it(abs.transitions[static_cast<size_t>(input[static_cast<size_t>(c)])], c); it; ++it)
        sum += it.value() * (active_cell[static_cast<size_t>(it.col())] ? S[static_cast<size_t>(it.col())] : 0.0);
      next[static_cast<size_t>(c)] = sum;
      change = std::max(change, std::abs(sum - S[static_cast<size_t>(c)]));
    }
    std::swap(S, next);
    if (change < 1e-12) break;
  }
  return S;
}

// The chain's bound with today's policy replaced by the slow input wherever it is within η of
// the bound (it is everywhere below p1): the DP's tie-break could have chosen it.
RobustDpResult slow_bound(const RobustDpResult& bound) {
  RobustDpResult slow = bound;
  for (size_t k = 0; k < slow.input.size(); ++k)
    if (slow.input[k] >= 0) slow.input[k] = 0;
  return slow;
}

TEST(ProgressPolicy, ChainTakesTheFastActionInEveryMode) {
  const ManualSynthesis exact = manual_synthesis(chain_text(0.0), no_delta(), 0.0);
  ASSERT_FALSE(exact.progress.applied);
  const std::int64_t N = exact.grid.num_cells;
  std::vector<std::uint8_t> active_cell(static_cast<size_t>(N));
  // The cells below p1 = [8, 10] (centres 0.25 … 7.75): entering p1 accepts.
  for (std::int64_t c = 0; c < N; ++c) active_cell[static_cast<size_t>(c)] = exact.dp.input[static_cast<size_t>(c)] >= 0 && c < 16;
  const RobustDpResult slow = slow_bound(exact.dp);
  // Both inputs are optimal: the slow policy's own value is within 1e-9 of the optimum everywhere.
  const std::vector<double> slow_value = dense_value(exact, slow.input, slow.next_layer, false);
  const std::vector<double> optimum = dense_value(exact, exact.dp.input, exact.dp.next_layer, true);
  for (size_t k = 0; k < optimum.size(); ++k) ASSERT_NEAR(slow_value[k], optimum[k], 1e-9) << "slot " << k;
  const std::vector<double> slow_steps = chain_steps(exact.exact_rows, slow.input, N, active_cell);
  ProgressSettings settings;
  settings.slack = 1e-6;
  for (const char* method : {"exact", "separable", "snapped"}) {
    const ManualSynthesis s = manual_synthesis(chain_text(0.0, method), no_delta(), 0.0);
    const RobustDpResult mode_slow = slow_bound(s.dp);
    ProgressChoice c;
    if (std::string(method) == "exact")
      c = progress_policy(s.exact_rows, s.dfa, s.successors, s.delta, s.layers, s.grid.inside, mode_slow, settings);
    else if (std::string(method) == "separable")
      c = progress_policy(s.separable(), s.dfa, s.successors, s.delta, s.layers, s.grid.inside, mode_slow, settings);
    else
      c = progress_policy(s.snapped(), s.dfa, s.successors, s.delta, s.layers, s.grid.inside, mode_slow, settings);
    EXPECT_TRUE(c.converged) << method;
    EXPECT_EQ(c.undecided_slots, 0) << method;
    // The fast input where it saves a step: from the centres 0.25 + 0.5k with k even, 8 − x̂ has
    // fractional part 0.75, so a slow first step costs one more (k odd: both take ⌈8 − x̂⌉, a tie,
    // and the bound's choice stays). The route takes about half the steps.
    for (std::int64_t cell = 0; cell < 15; cell += 2) EXPECT_EQ(c.input[static_cast<size_t>(cell)], 1) << method << " cell " << cell;
    EXPECT_GE(c.changed_slots, 8) << method;
    const std::vector<double> fast_steps = chain_steps(exact.exact_rows, c.input, N, active_cell);
    EXPECT_LT(fast_steps[0], 0.6 * slow_steps[0]) << method;
    // The recorded expected steps are the policy's own (the dense count; the snapped kernel is
    // another abstraction of the same chain).
    EXPECT_NEAR(c.expected_steps[0], fast_steps[0], std::string(method) == "snapped" ? 0.5 : 1e-2) << method;
  }
}

// The car park (experiments/carpark1d.toml, the paper's layers) with a given progress_slack.
Problem carpark_with_slack(double slack) {
  Problem p = load_problem(test::source_path("experiments/carpark1d.toml"));
  p.progress_slack = slack;
  return p;
}

TEST(ProgressPolicy, SlackZeroIsTodaysPolicyBitForBit) {
  const Synthesis zero = synthesize(carpark_with_slack(0.0));
  const Synthesis on = synthesize(carpark_with_slack(1e-6));
  EXPECT_FALSE(zero.progress.applied);
  ASSERT_TRUE(on.progress.applied);
  EXPECT_GT(on.progress.changed_slots, 0);
  // The bound's own DP is the same in both: today's values, before the optimisation.
  EXPECT_EQ(on.progress.bound_value, zero.dp.value);
  EXPECT_EQ(on.dp.iterations, zero.dp.iterations);
  // And the zero-slack synthesis is the DP itself: the same call with the synthesis's settings.
  RobustDpSettings dp;
  dp.tolerance = zero.grid_problem.synthesis_tolerance;
  dp.max_iterations = zero.grid_problem.max_iterations;
  dp.row_cells = slab_row_cells(zero.grid.cells);
  const RobustDpResult direct = solve_robust_dp(zero, zero.layers, dp);
  EXPECT_EQ(direct.value, zero.dp.value);
  EXPECT_EQ(direct.input, zero.dp.input);
  EXPECT_EQ(direct.next_layer, zero.dp.next_layer);
  EXPECT_EQ(direct.gap, zero.dp.gap);
  const PolicyTable t = make_policy_table(zero);
  EXPECT_TRUE(t.expected_steps.empty());
  EXPECT_EQ(t.progress_slack, 0.0);
}

// The steps' iteration on a synthesis's own abstraction with the nominal labels, as the synthesis runs it.
ProgressChoice steps_choice(const Synthesis& s, ProgressSettings settings) {
  const Eigen::MatrixXd outputs = s.grid.centers() * s.model.C.transpose();
  const EpsilonSuccessors nominal = epsilon_successors(s.dfa, outputs, 0.0, s.grid_problem.regions);
  settings.step_labels = &nominal;
  return progress_policy_on(s, settings);
}

// The extra DP (the steps' sweeps and the re-evaluation's) costs at most the bound's own sweeps
// (issue #28) on the car park, whose steps (≈ 95 from x0) are the slowest measured to settle
// (the first version took 65 + 45 = 110 sweeps against the bound's 104), with a drop below 2e-5;
// and the synthesis's relative steps tolerance (1e-3) makes the same choices as a steps
// iteration run to 1e-9.
TEST(ProgressPolicy, ExtraSweepsAtMostTheBoundsOwnAndTheChoicesOfAConvergedSteps) {
  const Synthesis zero = synthesize(carpark_with_slack(0.0));
  const Synthesis on = synthesize(carpark_with_slack(1e-6));
  ASSERT_TRUE(on.progress.applied);
  EXPECT_GT(on.progress.changed_slots, 0);
  EXPECT_EQ(on.progress.undecided_slots, 0);
  EXPECT_TRUE(on.progress.evaluation_certified);
  EXPECT_LE(on.progress.sweeps + on.progress.evaluation_sweeps, zero.dp.sweeps())
      << on.progress.sweeps << " + " << on.progress.evaluation_sweeps << " extra sweeps";
  // The re-evaluation reaches its fixed point (a policy step at a tenth of the DP's tolerance):
  // the initial bounds fall by at most 2e-5 (6.9e-5 when it stopped at the DP's tolerance without
  // one), so the paper's 0.3990 at x0 = −8 stays 0.3990.
  EXPECT_LE(make_policy_table(on).progress_initial_drop, 2e-5);
  ProgressSettings converged;
  converged.slack = 1e-6;
  converged.tolerance = 1e-9;
  converged.max_sweeps = 5000;
  const ProgressChoice reference = steps_choice(zero, converged);
  ASSERT_TRUE(reference.converged);
  EXPECT_GT(reference.sweeps, on.progress.sweeps);
  EXPECT_EQ(on.dp.input, reference.input);
  EXPECT_EQ(on.dp.next_layer, reference.next_layer);
  // The stored steps at x0 are the reference's within 5 % (value iteration from below stops short).
  const std::int64_t x0 = zero.grid.cell_of(*zero.grid_problem.initial_state);
  const std::int64_t at = zero.dp.index(0, zero.dfa.initial, x0);
  EXPECT_LE(on.progress.expected_steps[static_cast<size_t>(at)], reference.expected_steps[static_cast<size_t>(at)] * (1.0 + 1e-9));
  EXPECT_GE(on.progress.expected_steps[static_cast<size_t>(at)], 0.95 * reference.expected_steps[static_cast<size_t>(at)]);
}

// A re-evaluation that ends below its start V − 2ηS is not used: the synthesis keeps the bound's
// own policy and values, bit for bit, and says so. On the car park at η = 1e-8 the steps hit
// their budget unsettled, the start fails its check and is lowered, and the budget's 42
// evaluation sweeps end 6e-4 below it (0.0238 at x0 without the re-evaluation's policy steps,
// stored as the bound before this rule).
TEST(ProgressPolicy, ReEvaluationBelowItsStartKeepsTheBoundsPolicy) {
  const Synthesis zero = synthesize(carpark_with_slack(0.0));
  const Synthesis tiny = synthesize(carpark_with_slack(1e-8));
  EXPECT_FALSE(tiny.progress.applied);
  EXPECT_GT(tiny.progress.evaluation_sweeps, 0);
  EXPECT_EQ(tiny.dp.value, zero.dp.value);
  EXPECT_EQ(tiny.dp.input, zero.dp.input);
  EXPECT_EQ(tiny.dp.next_layer, zero.dp.next_layer);
  EXPECT_EQ(tiny.dp.gap, zero.dp.gap);
  bool warned = false;
  for (const std::string& w : tiny.warnings) warned = warned || w.find("progress_slack is not applied") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_TRUE(make_policy_table(tiny).expected_steps.empty());
}

// The steps sweeps choose 1 or all threads per sweep by measurement (SweepThreads), the DP's own
// sweeps too: the result may not depend on it. The car park on 1,000 cells (≥ 512: parallel
// loops), η = 1e-6, with 1 and with 2 threads: the same policy, steps and bound, bit for bit.
TEST(ProgressPolicy, SameResultForOneAndTwoThreads) {
  Problem p = carpark_with_slack(1e-6);
  p.cells = {1000};
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const Synthesis one = synthesize(p);
  omp_set_num_threads(2);
  const Synthesis two = synthesize(p);
  omp_set_num_threads(saved);
  ASSERT_TRUE(one.progress.applied);
  ASSERT_TRUE(two.progress.applied);
  EXPECT_GT(one.progress.changed_slots, 0);
  EXPECT_EQ(one.progress.sweeps, two.progress.sweeps);
  EXPECT_EQ(one.progress.evaluation_sweeps, two.progress.evaluation_sweeps);
  EXPECT_EQ(one.progress.expected_steps, two.progress.expected_steps);
  EXPECT_EQ(one.dp.input, two.dp.input);
  EXPECT_EQ(one.dp.next_layer, two.dp.next_layer);
  EXPECT_EQ(one.dp.value, two.dp.value);
}

// Small random problems (1-D and 2-D, one or two layers, optimised and fixed switching).
std::string random_text(std::mt19937_64& rng, int dim, const std::string& formula, int layers, bool fixed, double slack) {
  std::uniform_real_distribution<double> a(-0.6, 0.9), b(0.3, 1.0), sigma(0.3, 1.0);
  std::uniform_int_distribution<int> cells(4, dim == 1 ? 12 : 6);
  auto row = [&](auto gen) {
    std::ostringstream r;
    r << "[";
    for (int i = 0; i < dim; ++i) r << (i ? ", " : "") << gen(i);
    r << "]";
    return r.str();
  };
  std::ostringstream s;
  s << "[model]\nA = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? a(rng) : 0.0; });
  s << "]\nB = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? b(rng) : 0.0; });
  s << "]\nC = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? 1.0 : 0.0; });
  s << "]\nBw = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? sigma(rng) : 0.0; });
  s << "]\n[state_space]\nlower = " << row([](int) { return -4.0; }) << "\nupper = " << row([](int) { return 4.0; })
    << "\ncells = " << row([&](int) { return cells(rng); }) << "\n";
  s << "[inputs]\nlower = " << row([](int) { return -1.0; }) << "\nupper = " << row([](int) { return 1.0; })
    << "\npoints = " << row([](int) { return 3; }) << "\n[abstraction]\ntolerance = 1e-12\nmethod = \"exact\"\n";
  s << "[spec]\nformula = \"" << formula << "\"\n";
  s << "[spec.regions.p1]\nlower = " << row([](int) { return 1.0; }) << "\nupper = " << row([](int) { return 3.0; }) << "\n";
  s << "[spec.regions.p2]\nlower = " << row([](int d) { return d == 0 ? -3.0 : -4.0; }) << "\nupper = " << row([](int d) { return d == 0 ? -1.0 : 4.0; }) << "\n";
  s << "[spec.regions.p3]\nlower = " << row([](int) { return -1.0; }) << "\nupper = " << row([](int) { return 0.5; }) << "\n";
  for (int i = 0; i < layers; ++i) s << "[[layers]]\nepsilon = " << 0.4 / (i + 1) << "\n";
  if (fixed) {
    s << "[switching]\nmode = \"fixed\"\n";
    for (int i = 1; i <= layers; ++i) {
      if (i < layers)
        s << "[[switching.rules]]\nfrom = " << i << "\nto = " << i + 1 << "\nregion = { lower = "
          << row([](int) { return -4.0; }) << ", upper = " << row([](int d) { return d == 0 ? 0.0 : 4.0; }) << " }\n";
      s << "[[switching.rules]]\nfrom = " << i << "\nto = " << i << "\n";
    }
  }
  s << "[synthesis]\ntolerance = 1e-11\nmax_iterations = 100000\nprogress_slack = " << slack << "\n";
  return s.str();
}

TEST(ProgressPolicy, ReEvaluatedBoundIsTheStoredPolicysValueAndNeverAboveTheOptimum) {
  std::mt19937_64 rng(2026122028);
  const char* formulas[] = {"!p2 U p1", "F p1", "F(p1 & F p3)", "!p2 U (p3 & (!p2 U p1))"};
  int changed = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const double slack = trial % 2 == 0 ? 1e-3 : 1e-6;
    const int layers = 1 + trial % 2 + (trial % 3 == 0 ? 0 : 0);
    const std::string text = random_text(rng, 1 + (trial / 2) % 2, formulas[trial % 4], layers, trial % 4 == 3 && layers > 1, slack);
    Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(layers, layers);
    if (layers > 1) delta << 0.002, 0.01, 0.03, 0.001;
    const ManualSynthesis s = manual_synthesis(text, delta, slack);
    ASSERT_TRUE(s.progress.applied) << trial;
    changed += s.progress.changed_slots > 0 ? 1 : 0;
    const std::vector<double> truth = dense_value(s, s.dp.input, s.dp.next_layer, false);
    const std::vector<double> optimum = dense_value(s, s.dp.input, s.dp.next_layer, true);
    double above = 0.0, below = 0.0, over_optimum = 0.0, over_upper = 0.0, beyond_allowance = 0.0;
    for (size_t k = 0; k < truth.size(); ++k) {
      if (s.dp.input[k] < 0) continue;
      above = std::max(above, s.dp.value[k] - truth[k]);
      below = std::max(below, truth[k] - s.dp.value[k]);
      over_optimum = std::max(over_optimum, truth[k] - optimum[k]);
      if (s.dp.upper_certified) over_upper = std::max(over_upper, s.dp.value[k] - s.dp.upper_value[k]);
      // The drop from the optimum is at most η per expected step (docs/solver.md), plus the
      // solver's tolerance below its fixed point.
      const double steps = s.progress.expected_steps[k];
      if (std::isfinite(steps))
        beyond_allowance = std::max(beyond_allowance, optimum[k] - s.dp.value[k] - slack * (steps + 1.0) - 1e-7);
    }
    EXPECT_LE(above, 1e-12) << "trial " << trial << ": the stored bound is above the stored policy's robust value";
    EXPECT_LE(below, 1e-6) << "trial " << trial;
    EXPECT_LE(over_optimum, 1e-12) << "trial " << trial;
    EXPECT_LE(over_upper, 0.0) << "trial " << trial;
    EXPECT_LE(beyond_allowance, 0.0) << "trial " << trial;
    if (s.dp.upper_certified) {
      double gap = 0.0;
      for (size_t k = 0; k < truth.size(); ++k)
        if (s.dp.input[k] >= 0) gap = std::max(gap, s.dp.upper_value[k] - s.dp.value[k]);
      EXPECT_EQ(s.dp.gap, gap) << "trial " << trial << ": the gap is that of the stored values";
    }
  }
  EXPECT_GE(changed, 3) << "too few problems where the optimisation changed the policy to test anything";
}

TEST(ProgressPolicy, SlackIsCheckedAndTheStepsReachThePolicyFileAndQuery) {
  EXPECT_THROW(parse_problem(chain_text(-1.0)), Error);
  try {
    parse_problem(chain_text(1.5));
    FAIL() << "progress_slack = 1.5 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("synthesis.progress_slack"), std::string::npos) << e.what();
  }
  const Synthesis s = synthesize(carpark_with_slack(1e-6));
  const PolicyTable t = make_policy_table(s);
  ASSERT_FALSE(t.expected_steps.empty());
  EXPECT_GE(t.progress_drop, 0.0);
  EXPECT_GE(t.progress_initial_drop, 0.0);
  EXPECT_LE(t.progress_initial_drop, t.progress_drop);
  const std::string dir = test::make_temp_dir("progress");
  write_policy_file(dir + "/chain.h5", t);
  const PolicyTable back = read_policy_file(dir + "/chain.h5");
  EXPECT_EQ(back.expected_steps, t.expected_steps);
  EXPECT_EQ(back.progress_slack, 1e-6);
  EXPECT_EQ(back.progress_sweeps, t.progress_sweeps);
  const test::CommandResult q = test::run_mlsr("query " + dir + "/chain.h5 --x0 -8 --json");
  ASSERT_EQ(q.exit_code, 0) << q.err;
  const nlohmann::json j = nlohmann::json::parse(q.out);
  ASSERT_TRUE(j["expected_steps"].is_number()) << q.out;
  const InitialDecision d = initial_decision(t, Eigen::VectorXd::Constant(1, -8.0));
  ASSERT_GE(d.layer, 0);
  EXPECT_EQ(j["expected_steps"].get<double>(), t.expected_steps[static_cast<size_t>(t.index(d.layer, d.dfa_state, d.cell))]);
  EXPECT_GT(j["expected_steps"].get<double>(), 10.0);  // from −8 to P ⊂ [5, 6] with |u| ≤ 1
}

}  // namespace
}  // namespace mlsr
