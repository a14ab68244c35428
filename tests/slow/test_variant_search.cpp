// Slow (each search runs every variant to its end; 6-9 s each on the loaded machine, above the
// unit suite's 3 s).
// The outer search of `mlsr tune` (synth/search/variant_search.hpp, issue #35): on a small 2-D
// problem it picks the best of the explicit combinations (shape × interface × mode, each run on
// its own: an exhaustive oracle); screening and early stopping give the same winner as the
// exhaustive evaluation of the same variants on the 2-D problem (the car park:
// tests/slow/test_tune_slow.cpp), the DP sweeps of both printed; the early stop's upper bound (the interval check's upper
// values after a few sweeps) is ≥ the fully converged objective on random small problems.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <string>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/variant_search.hpp"

namespace mlsr {
namespace {

// Two decoupled axes (two blocks: block and snapped modes both apply), reach p1 avoiding p2.
std::string reach2d(double budget) {
  std::ostringstream t;
  t << "name = \"reach2d\"\n[model]\nA = [[0.9, 0.0], [0.0, 0.8]]\nB = [[0.5, 0.0], [0.0, 0.5]]\n"
       "C = [[1.0, 0.0], [0.0, 1.0]]\nBw = [[0.4, 0.0], [0.0, 0.4]]\n"
       "[state_space]\nlower = [-4.0, -4.0]\nupper = [4.0, 4.0]\ncells = [12, 12]\n"
       "[inputs]\nlower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [3, 3]\n"
       "[spec]\nformula = \"!p2 U p1\"\n[spec.regions.p1]\nlower = [1.5, -1.5]\nupper = [3.5, 1.5]\n"
       "[spec.regions.p2]\nlower = [-1.0, 1.5]\nupper = [1.0, 4.0]\n"
       "[layers_auto]\ncount = 2\nbudget_seconds = "
    << budget << "\n[synthesis]\ninitial_state = [-2.0, 0.0]\n";
  return t.str();
}

Problem carpark1d() { return load_problem(test::source_path("experiments/carpark1d.toml")); }

VariantSearchOptions options(bool screen, bool early_stop, double budget) {
  VariantSearchOptions o;
  o.budget_seconds = budget;  // large: every search runs to its end, never cut by time (deterministic)
  o.screen = screen;
  o.early_stop = early_stop;
  o.layers.sweep_points = 3;
  o.layers.synthesis.threads = 1;
  return o;
}

double winner_objective(const VariantSearchResult& r) { return r.variants[static_cast<size_t>(r.winner)].objective; }

TEST(VariantSearch, PicksTheBestOfTheExplicitCombinations) {
  const Problem p = parse_problem(reach2d(1e4), "reach2d.toml");
  const VariantSearchOptions o = options(false, false, 1e4);
  // The oracle: every variant's layer search run on its own, the best objective.
  double best = -1.0;
  int feasible = 0;
  const std::vector<TriedVariant> variants = problem_variants(p);
  EXPECT_EQ(variants.size(), 12u);  // {the file's method (auto), snapped} × {ellipsoid, box} × {none, 0.1, 0.9}
  for (const TriedVariant& v : variants) {
    try {
      LayerSearchOptions lo = o.layers;
      lo.early_stop = false;
      const LayerSearchResult r = search_layers(variant_problem(p, v, 1e4 / 13), lo);
      best = std::max(best, r.configurations[static_cast<size_t>(r.winner)].objective);
      ++feasible;
    } catch (const Error& e) {
      ASSERT_EQ(e.kind(), ErrorKind::bad_input) << e.what();
    }
  }
  ASSERT_GE(feasible, 2);
  const VariantSearchResult r = search_variants(p, o);
  EXPECT_EQ(winner_objective(r), best);
  EXPECT_EQ(r.best.configurations[static_cast<size_t>(r.best.winner)].objective, best);
}

// Screening and early stopping against the exhaustive evaluation of the same variants.
// The sweeps of both are printed; the cost-aware search uses at most half of them (the probes
// resumed by their full DPs, the losing variants left after their single layers).
void expect_same_winner(const Problem& p) {
  const VariantSearchResult exhaustive = search_variants(p, options(false, false, 1e4));
  const VariantSearchResult fast = search_variants(p, options(true, true, 1e4));
  EXPECT_EQ(fast.winner, exhaustive.winner);
  EXPECT_EQ(winner_objective(fast), winner_objective(exhaustive));
  EXPECT_EQ(fast.best.synthesis.dp.value, exhaustive.best.synthesis.dp.value);
  int stopped = 0;
  for (const TriedVariant& v : fast.variants) stopped += v.stopped_early;
  EXPECT_GT(stopped, 0);
  std::printf("%lld DP sweeps with screening and early stop, %lld exhaustive\n",
              static_cast<long long>(fast.total_sweeps), static_cast<long long>(exhaustive.total_sweeps));
  // Issue #35's target: at most half the exhaustive evaluation's work (measured: 1434 of 3677 sweeps).
  EXPECT_LE(2 * fast.total_sweeps, exhaustive.total_sweeps);
  // Every stopped candidate's upper bound is below the winner's bound.
  for (const auto& c : fast.best.configurations)
    if (c.stopped_early) {
      EXPECT_LT(c.upper_objective, winner_objective(fast));
      EXPECT_LE(c.objective, c.upper_objective);
    }
}

TEST(VariantSearch, ScreeningAndEarlyStopKeepTheWinnerIn2D) {
  expect_same_winner(parse_problem(reach2d(1e4), "reach2d.toml"));
}

// A random 1-D reach-avoid problem (fixed seed): A, B, the noise, the regions and ε.
std::string random_problem(std::mt19937& rng) {
  std::uniform_real_distribution<double> a(0.6, 1.05), b(0.2, 0.8), s(0.3, 1.0), c(1.0, 6.0), w(0.6, 2.0);
  const double centre = c(rng), width = w(rng);
  std::ostringstream t;
  t << "[model]\nA = [[" << a(rng) << "]]\nB = [[" << b(rng) << "]]\nC = [[1.0]]\nBw = [[" << s(rng) << "]]\n"
    << "[state_space]\nlower = [-8.0]\nupper = [8.0]\ncells = [80]\n[inputs]\nlower = [-1.0]\nupper = [1.0]\npoints = [5]\n"
    << "[spec]\nformula = \"!p2 U p1\"\n[spec.regions.p1]\nlower = [" << centre - 0.5 * width << "]\nupper = ["
    << centre + 0.5 * width << "]\n[spec.regions.p2]\nlower = [" << centre + 0.5 * width << "]\nupper = [8.0]\n"
    << "[[layers]]\nepsilon = " << 0.2 + 0.2 * width << "\n[similarity]\nD = [[1.0]]\n"
    << "[synthesis]\ninitial_state = [-5.0]\n";
  return t.str();
}

TEST(VariantSearch, EarlyStopUpperBoundIsAboveTheConvergedValue) {
  std::mt19937 rng(35);
  int checked = 0;
  for (int k = 0; k < 12; ++k) {
    const Problem p = parse_problem(random_problem(rng), "random.toml");
    SynthesisOptions probe;
    probe.upper_bound = false;
    probe.interval_check = true;
    probe.max_iterations = 8 + 4 * k;
    probe.threads = 1;
    Synthesis s;
    try {
      s = synthesize(p, probe);
    } catch (const Error& e) {
      ASSERT_EQ(e.kind(), ErrorKind::bad_input) << e.what();
      continue;
    }
    if (!s.dp.upper_certified) continue;
    const double upper = layer_search::objective_with_values(make_policy_table(s), s.dp.upper_value, p);
    SynthesisOptions full;
    full.threads = 1;
    const Synthesis converged = synthesize(p, full);
    ASSERT_TRUE(converged.dp.converged);
    const double value = initial_decision(make_policy_table(converged), *p.initial_state).lower_bound;
    EXPECT_GE(upper, value) << k;
    EXPECT_LE(initial_decision(make_policy_table(s), *p.initial_state).lower_bound, value + 1e-12) << k;
    ++checked;
  }
  EXPECT_GE(checked, 8);
}

TEST(VariantSearch, RefusesABadBudget) {
  for (double b : {0.0, -1.0, std::nan("")}) {
    try {
      search_variants(carpark1d(), options(true, true, 0.0 * b + b));
      ADD_FAILURE() << b;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::bad_input);
      EXPECT_NE(std::string(e.what()).find("expected a number of seconds > 0"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace mlsr
