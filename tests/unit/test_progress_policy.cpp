// The progress optimisation after the bound (issue #28; synth/dp/progress_policy.hpp, docs/solver.md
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
#include "support/manual_synthesis.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/progress_stage.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis.hpp"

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
  const std::vector<double> slow_value = dense_value(exact, slow.input, slow.next_layer, DenseEvaluation{});
  const std::vector<double> optimum = dense_value(exact, exact.dp.input, exact.dp.next_layer, DenseEvaluation{true});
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
    const std::vector<double> truth = dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{});
    const std::vector<double> optimum = dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{true});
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
