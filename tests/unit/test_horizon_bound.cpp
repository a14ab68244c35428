// The stored policy's bound within the verifier's horizon (synth/dp/horizon_bound.hpp, issue #37):
// on a 1-D chain where "stay" costs only the cost floor (δ = 0) the DP's policy goes and its bound
// within H equals its bound, while the same chain with "stay" forced evaluates to 0 (not to V*);
// on small random problems the bound within H is V − u_H with u_H an independent dense H-step
// evaluation of the worst-case undecided probability (the controller's own layer rule), and it
// is never above an independent dense H-step evaluation of the stored policy's value, nor above
// the bound; the policy file carries it, and a file whose bound within H exceeds its bound is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <random>
#include <sstream>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/logic/decision_depth.hpp"
#include "common/model/slab_partition.hpp"
#include "support/manual_synthesis.hpp"
#include "support/test_support.hpp"
#include "synth/dp/horizon_bound.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

// A chain on [0, 10] (20 cells of 0.5) towards p1 = [8, 10]: input 0 stays (B u = 0), input 1
// moves by 1.0. The noise (σ = 0.02, 12.5 σ to a cell border) never moves a staying state out
// of its cell above the truncation (1e-12), so "stay" is a closed loop that never reaches p1.
std::string stay_or_go_text(const std::string& method) {
  std::ostringstream s;
  s << "[model]\nA = [[1.0]]\nB = [[1.0]]\nC = [[1.0]]\nBw = [[0.02]]\n"
    << "[state_space]\nlower = [0.0]\nupper = [10.0]\ncells = [20]\n"
    << "[inputs]\nlower = [0.0]\nupper = [1.0]\npoints = [2]\n"
    << "[abstraction]\ntolerance = 1e-12\nmethod = \"" << method << "\"\n"
    << "[spec]\nformula = \"F p1\"\n[spec.regions.p1]\nlower = [8.0]\nupper = [10.0]\n"
    << "[[layers]]\nepsilon = 0.01\n[synthesis]\ntolerance = 1e-10\n";
  return s.str();
}

RobustDpSettings settings_of(const Synthesis& s) {
  RobustDpSettings dp;
  dp.tolerance = s.problem.synthesis_tolerance;
  dp.max_iterations = s.problem.max_iterations;
  dp.row_cells = slab_row_cells(s.grid.cells);
  return dp;
}

TEST(HorizonBound, StayThatCostsOnlyTheFloorIsNotStoredAndForcedItsBoundIsZero) {
  for (const std::string method : {"exact", "separable", "snapped"}) {
    const ManualSynthesis s = manual_synthesis(stay_or_go_text(method), no_delta(), 0.0);
    const RobustDpSettings dp = settings_of(s);
    // Below p1 (cells 0–15; from a cell in p1 every input accepts at the next step, so both tie).
    const auto below_p1 = [&](size_t k) { return s.dp.input[k] >= 0 && static_cast<std::int64_t>(k) % s.dp.num_cells < 16; };
    int active = 0;
    for (size_t k = 0; k < s.dp.input.size(); ++k) {
      if (!below_p1(k)) continue;
      ++active;
      EXPECT_EQ(s.dp.input[k], 1) << method << " slot " << k << ": the stored policy waits";
    }
    ASSERT_EQ(active, 16) << method;
    // The DP's own policy decides within 8 steps: its bound within 1000 steps is its bound, and
    // the geometric tail ends the iteration long before 1000 sweeps.
    const HorizonBound go = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, 1000, 1e-9);
    EXPECT_LT(go.sweeps, 40) << method << ": a chain of 8 steps needs no more sweeps";
    for (size_t k = 0; k < go.value.size(); ++k)
      if (s.dp.input[k] >= 0) {
        EXPECT_NEAR(go.value[k], s.dp.value[k], 1e-12) << method << " slot " << k;
      }
    // "Stay" forced everywhere: its own value, from below, is 0 below p1 — not V* — and so is its
    // bound within the horizon (its runs stay undecided).
    RobustDpResult stay = s.dp;
    for (auto& u : stay.input)
      if (u >= 0) u = 0;
    const RobustDpResult solved = evaluate_robust_policy(s.exact_rows, s.dfa, s.successors, s.delta, s.layers, dp,
                                                         FixedPolicy{&stay.input, &stay.next_layer});
    stay.value = solved.value;
    const HorizonBound waiting = horizon_bound(dp_model_of(s), s.layers, stay, dp, 1000, 1e-9);
    EXPECT_EQ(waiting.largest_undecided, 1.0) << method << ": a loop never decides";
    for (size_t k = 0; k < waiting.value.size(); ++k) {
      if (!below_p1(k)) continue;
      EXPECT_GT(s.dp.value[k], 0.99) << method << " slot " << k;
      EXPECT_EQ(solved.value[k], 0.0) << method << " slot " << k << ": a loop that never reaches p1 has value 0";
      EXPECT_EQ(waiting.value[k], 0.0) << method << " slot " << k;
    }
  }
}

TEST(HorizonBound, IsBelowADenseEvaluationOfTheStoredPolicyWithinHSteps) {
  std::mt19937_64 rng(2026122537);
  const char* formulas[] = {"!p2 U p1", "F p1", "F(p1 & F p3)", "!p2 U (p3 & (!p2 U p1))"};
  int short_of_bound = 0, tail_stops = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const int layers = 1 + trial % 2;
    const std::string text =
        random_text(rng, 1 + (trial / 2) % 2, formulas[trial % 4], layers, trial % 4 == 3 && layers > 1, 0.0);
    Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(layers, layers);
    if (layers > 1) delta << 0.0, 0.01, 0.03, 0.0;
    const ManualSynthesis s = manual_synthesis(text, delta, 0.0);
    const RobustDpSettings dp = settings_of(s);
    for (const std::int64_t H : {1, 4, 25}) {
      // margin 0: no early stop, so that u_H itself is compared with H dense steps.
      const HorizonBound h = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, H, 0.0);
      const std::vector<double> truth = dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, H});
      const std::vector<double> undecided =
          dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, H, true});
      EXPECT_TRUE(h.exact) << trial << " H " << H;
      double above_truth = 0.0, off_formula = 0.0;
      for (size_t k = 0; k < truth.size(); ++k) {
        if (s.dp.input[k] < 0) continue;
        above_truth = std::max(above_truth, h.value[k] - truth[k]);
        // max(V − u_H, V_H) within V (V_H computed with the DP's costs δ + slack + floor: below the dense δ-only one).
        const double tail = std::clamp(s.dp.value[k] - undecided[k], 0.0, s.dp.value[k]);
        const double expected = h.direct ? std::max(tail, std::min(truth[k], s.dp.value[k])) : tail;
        off_formula = std::max(off_formula, std::abs(h.value[k] - expected));
        EXPECT_LE(h.value[k], s.dp.value[k]) << trial;
        if (h.value[k] < s.dp.value[k] - 1e-6) ++short_of_bound;
      }
      EXPECT_LE(above_truth, 0.0) << "trial " << trial << " H " << H << ": above the policy's value within H steps";
      EXPECT_LE(off_formula, 1e-10) << "trial " << trial << " H " << H << ": not max(V − u_H, V_H)";
    }
    // With the tail (stop once ρ^⌊H/k⌋ ≤ 1e-6) the result stays below the value within H.
    const HorizonBound stopped = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, 1000, 1e-6);
    tail_stops += stopped.exact ? 0 : 1;
    const std::vector<double> truth = dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, 1000});
    for (size_t k = 0; k < truth.size(); ++k)
      if (s.dp.input[k] >= 0) {
        EXPECT_LE(stopped.value[k], truth[k]) << trial;
        if (!stopped.exact) {
          EXPECT_GE(stopped.value[k], s.dp.value[k] - 1e-6) << trial;
        }
      }
  }
  EXPECT_GT(short_of_bound, 20) << "too few slots where the horizon bites to test anything";
  EXPECT_GT(tail_stops, 3) << "the geometric tail never ended an iteration early";
}

// A slow but steady policy: a chain on [0, 10] (100 cells) towards p1 = [9, 10] with a small
// drift against noise, so runs take hundreds of steps and u_k decays at a settled rate. The tail's
// certificate (u_H ≤ f·ũ_k, synth/dp/undecided_tail.cpp) ends the iteration long before H, and the
// deficit it stores (V − stored) covers an independent dense H-step evaluation of u_H at every
// slot; the stored bound stays below the dense value within H.
std::string slow_chain_text(double drift, double noise) {
  std::ostringstream s;
  s << "[model]\nA = [[1.0]]\nB = [[1.0]]\nC = [[1.0]]\nBw = [[" << noise << "]]\n"
    << "[state_space]\nlower = [0.0]\nupper = [10.0]\ncells = [100]\n"
    << "[inputs]\nlower = [0.0]\nupper = [" << drift << "]\npoints = [2]\n"
    << "[abstraction]\ntolerance = 1e-12\nmethod = \"exact\"\n"
    << "[spec]\nformula = \"F p1\"\n[spec.regions.p1]\nlower = [9.0]\nupper = [10.0]\n"
    << "[[layers]]\nepsilon = 0.01\n[synthesis]\ntolerance = 1e-10\n";
  return s.str();
}

TEST(HorizonBound, ASettledDecayCertifiesTheTailWithoutTheDirectSweeps) {
  int certified_early = 0;
  for (const double drift : {0.05, 0.02})
    for (const double noise : {0.05, 0.15}) {
      const ManualSynthesis s = manual_synthesis(slow_chain_text(drift, noise), no_delta(), 0.0);
      const RobustDpSettings dp = settings_of(s);
      for (const std::int64_t H : {400, 1500}) {
        const HorizonBound h = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, H, 1e-9);
        const std::vector<double> truth = dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, H});
        const std::vector<double> undecided =
            dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, H, true});
        double uncovered = 0.0, above_truth = 0.0, largest_deficit = 0.0;
        for (size_t k = 0; k < truth.size(); ++k) {
          if (s.dp.input[k] < 0) continue;
          above_truth = std::max(above_truth, h.value[k] - truth[k]);
          const double deficit = s.dp.value[k] - h.value[k];
          largest_deficit = std::max(largest_deficit, deficit);
          if (!h.direct) uncovered = std::max(uncovered, std::min(s.dp.value[k], undecided[k]) - deficit);
        }
        const std::string what = "drift " + std::to_string(drift) + " noise " + std::to_string(noise) + " H " + std::to_string(H);
        EXPECT_LE(above_truth, 0.0) << what << ": above the policy's value within H steps";
        EXPECT_LE(uncovered, 1e-12) << what << ": the tail's deficit is below the dense u_H";
        if (!h.exact && !h.direct && h.tail_factor < 0.5 && largest_deficit < 0.5 && h.sweeps < H / 2) ++certified_early;
      }
    }
  EXPECT_GE(certified_early, 2) << "the settled decay never ended the tail early with a useful bound";
}

// A decay of one rate: x⁺ = û + w (A = 0, one input), so every cell has the same next-state
// distribution and u_k = c·r^(k−1) at every slot; the lag-1 certificate is then tight, and the
// deficit the tail stores must still cover the dense u_H (a certificate that claimed a single step
// more than it may would fall below it by a factor r).
TEST(HorizonBound, AOneRateDecayIsCertifiedTightlyAndNeverBelowTheDenseTail) {
  const std::string text =
      "[model]\nA = [[0.0]]\nB = [[1.0]]\nC = [[1.0]]\nBw = [[3.0]]\n"
      "[state_space]\nlower = [0.0]\nupper = [10.0]\ncells = [50]\n"
      "[inputs]\nlower = [4.9]\nupper = [5.1]\npoints = [1]\n"
      "[abstraction]\ntolerance = 1e-12\nmethod = \"exact\"\n"
      "[spec]\nformula = \"F p1\"\n[spec.regions.p1]\nlower = [9.0]\nupper = [10.0]\n"
      "[[layers]]\nepsilon = 0.01\n[synthesis]\ntolerance = 1e-12\n";
  const ManualSynthesis s = manual_synthesis(text, no_delta(), 0.0);
  const RobustDpSettings dp = settings_of(s);
  const std::int64_t H = 150;
  const HorizonBound h = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, H, 1e-12);
  const std::vector<double> undecided =
      dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, H, true});
  ASSERT_FALSE(h.exact);
  ASSERT_FALSE(h.direct) << "a settled decay needs no direct sweeps";
  EXPECT_LT(h.sweeps, H / 2);
  double uncovered = -1.0, loosest = 0.0;
  for (size_t k = 0; k < undecided.size(); ++k) {
    if (s.dp.input[k] < 0 || !(undecided[k] > 1e-300)) continue;
    const double deficit = s.dp.value[k] - h.value[k];
    uncovered = std::max(uncovered, std::min(s.dp.value[k], undecided[k]) - deficit);
    loosest = std::max(loosest, deficit / undecided[k]);
  }
  EXPECT_GE(uncovered, -1.0) << "no slot with an undecided probability to compare";
  // 1e-15: the rounding of V − stored (values near 0.2) is ~3e-17; u_H here is ~2e-10.
  EXPECT_LE(uncovered, 1e-15) << "the tail's deficit is below the dense u_H";
  EXPECT_LT(loosest, 1.01) << "one rate: the certificate should be within 1 % of the dense u_H";
}

// A bounded formula (no cycle among the DFA's active states) decides every run within d steps,
// so for H ≥ d the bound within H is the bound itself with no sweep (decision_depth), and it is
// never above an independent dense evaluation of the stored policy within H steps; below d the
// iteration runs as before.
TEST(HorizonBound, ABoundedFormulaNeedsNoSweepAndItsBoundIsReachedWithinH) {
  std::mt19937_64 rng(2026122538);
  const char* formulas[] = {"G[0,3] !p2", "X[3] p1", "G[0,2] !p2 & X[3] p1", "F[0,4] p1", "!p2 U[0,3] p1"};
  int informative = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const int layers = 1 + trial % 2;
    const std::string text = random_text(rng, 1 + (trial / 2) % 2, formulas[trial % 5], layers, false, 0.0);
    Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(layers, layers);
    if (layers > 1) delta << 0.0, 0.01, 0.03, 0.0;
    const ManualSynthesis s = manual_synthesis(text, delta, 0.0);
    const RobustDpSettings dp = settings_of(s);
    const std::optional<int> depth = decision_depth(s.dfa);
    ASSERT_TRUE(depth.has_value()) << formulas[trial % 5];
    for (const std::int64_t H : {static_cast<std::int64_t>(*depth), std::int64_t{25}}) {
      const HorizonBound h = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, H, 0.0);
      EXPECT_EQ(h.sweeps, 0) << trial << " H " << H;
      EXPECT_TRUE(h.exact);
      const std::vector<double> truth = dense_value(s, s.dp.input, s.dp.next_layer, DenseEvaluation{false, &s.dp.value, H});
      for (size_t k = 0; k < truth.size(); ++k) {
        if (s.dp.input[k] < 0) continue;
        EXPECT_EQ(h.value[k], s.dp.value[k]) << trial;
        EXPECT_LE(h.value[k], truth[k]) << "trial " << trial << " H " << H << " slot " << k << ": V not reached within H";
        if (s.dp.value[k] > 0.05) ++informative;
      }
    }
    // One step short of d the iteration runs (and ends at the fixed point u = 0 or below V).
    if (*depth > 1) {
      const HorizonBound short_h = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, *depth - 1, 0.0);
      EXPECT_GT(short_h.sweeps, 0) << trial;
    }
  }
  EXPECT_GT(informative, 50) << "too few slots with a positive bound to test anything";
}

// The layer after a step is the controller's (by the stored values), not another: with the
// stored values of two layers swapped, the undecided probability follows the swapped order.
TEST(HorizonBound, FollowsTheControllersLayerAfterAStep) {
  std::mt19937_64 rng(2026122538);
  const ManualSynthesis s = manual_synthesis(random_text(rng, 1, "!p2 U p1", 2, false, 0.0),
                                             (Eigen::MatrixXd(2, 2) << 0.0, 0.01, 0.03, 0.0).finished(), 0.0);
  // Every slot switches to layer 2, so that the layer after a step is a choice between 1 and 2.
  RobustDpResult swapped = s.dp;
  const std::int64_t N = s.dp.num_cells;
  const int Q = s.dp.num_states;
  for (auto& j : swapped.next_layer)
    if (j >= 0) j = 1;
  const int M = s.exact_rows.num_inputs();
  for (int q = 0; q < Q; ++q)  // and the two layers apply opposite inputs, so that their runs differ
    for (std::int64_t c = 0; c < N; ++c)
      if (swapped.input[static_cast<size_t>(s.dp.index(1, q, c))] >= 0)
        swapped.input[static_cast<size_t>(s.dp.index(1, q, c))] = M - 1 - swapped.input[static_cast<size_t>(s.dp.index(0, q, c))];
  // Stored values that prefer layer 2 (0.25 in layer 1, 0.75 in layer 2), and the opposite order.
  std::vector<double> prefer_first = swapped.value;
  for (int q = 0; q < Q; ++q)
    for (std::int64_t c = 0; c < N; ++c)
      if (!s.dfa.accepting[static_cast<size_t>(q)]) {
        swapped.value[static_cast<size_t>(s.dp.index(0, q, c))] = prefer_first[static_cast<size_t>(s.dp.index(1, q, c))] = 0.25;
        swapped.value[static_cast<size_t>(s.dp.index(1, q, c))] = prefer_first[static_cast<size_t>(s.dp.index(0, q, c))] = 0.75;
      }
  const RobustDpSettings dp = settings_of(s);
  const HorizonBound h = horizon_bound(dp_model_of(s), s.layers, swapped, dp, 25, 0.0);
  const std::vector<double> by_controller =
      dense_value(s, swapped.input, swapped.next_layer, DenseEvaluation{false, &swapped.value, 25, true});
  const std::vector<double> by_other = dense_value(s, swapped.input, swapped.next_layer, DenseEvaluation{false, &prefer_first, 25, true});
  const std::vector<double> value = dense_value(s, swapped.input, swapped.next_layer, DenseEvaluation{false, &swapped.value, 25});
  double difference = 0.0;
  for (size_t k = 0; k < by_controller.size(); ++k) {
    if (swapped.input[k] < 0) continue;
    const double tail = std::clamp(swapped.value[k] - by_controller[k], 0.0, swapped.value[k]);
    EXPECT_NEAR(h.direct ? std::max(tail, std::min(value[k], swapped.value[k])) : tail, h.value[k], 1e-10) << k;
    difference = std::max(difference, std::abs(by_other[k] - by_controller[k]));
  }
  EXPECT_GT(difference, 1e-3) << "the two layer orders give the same probabilities here: the test shows nothing";
}

TEST(HorizonBound, PolicyFileCarriesItAndRefusesOneAboveTheBound) {
  const std::string dir = test::make_temp_dir("horizon_file");
  Problem p = load_problem(test::source_path("experiments/carpark1d.toml"));
  p.verify.horizon = 50;
  const Synthesis s = synthesize(p);
  ASSERT_EQ(s.horizon.horizon, 50);
  PolicyTable t = make_policy_table(s);
  const std::string path = dir + "/policy.h5";
  write_policy_file(path, t);
  const PolicyTable back = read_policy_file(path);
  EXPECT_EQ(back.horizon, 50);
  EXPECT_EQ(back.horizon_value, t.horizon_value);
  EXPECT_EQ(back.initial_horizon_bound, t.initial_horizon_bound);
  const InitialDecision d = initial_decision(back, *back.initial_state);
  EXPECT_LE(d.horizon_bound, d.lower_bound);
  EXPECT_LT(d.horizon_bound, d.lower_bound - 1e-3) << "50 steps from x0 = -8 should cost something";
  EXPECT_GT(d.horizon_bound, 0.0);
  // A bound within the horizon above the bound is a foreign or damaged file.
  for (size_t k = 0; k < t.horizon_value.size(); ++k)
    if (t.input[k] >= 0 && t.value[k] < 0.9) {
      t.horizon_value[k] = t.value[k] + 0.05;
      break;
    }
  write_policy_file(path, t);
  try {
    read_policy_file(path);
    ADD_FAILURE() << "a bound within the horizon above the bound was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/policy/horizon_value"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

TEST(HorizonBound, CanBeSwitchedOffAndTheKeyIsChecked) {
  const std::string text = test::read_file(test::source_path("experiments/carpark1d.toml"));
  const PolicyTable off = make_policy_table(synthesize(parse_problem(text + "\n[verify]\nhorizon_bound = false\n", "off.toml")));
  EXPECT_EQ(off.horizon, 0);
  EXPECT_TRUE(off.horizon_value.empty());
  const InitialDecision d = initial_decision(off, *off.initial_state);
  EXPECT_EQ(d.horizon_bound, d.lower_bound) << "without one, the bound within the horizon is the bound";
  try {
    parse_problem(text + "\n[verify]\nhorizon_bound = 3\n", "bad.toml");
    ADD_FAILURE() << "a number for verify.horizon_bound was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("verify.horizon_bound"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("true or false"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mlsr
