// fold_zero_candidates (synth/dp/bellman_rule.hpp) against fold_candidates with all-zero
// expectations: the same values, choices and running maxima on random workspaces, with ties
// (several layers of equal cost, incumbents at every input and layer, upper and lower
// operators, optimal and fixed switching) — the rule the contracted sweep relies on.
#include <gtest/gtest.h>

#include <random>

#include "synth/dp/bellman_rule.hpp"

namespace mlsr {
namespace {

struct FoldCase {
  dp::Workspace w;
  LayerStructure layers;
  Eigen::MatrixXd delta;
};

FoldCase random_case(std::mt19937& rng, bool fixed) {
  FoldCase c;
  dp::Workspace& w = c.w;
  w.L = 1 + static_cast<int>(rng() % 3);
  w.A = 1 + static_cast<int>(rng() % 4);
  w.M = 2 + static_cast<int>(rng() % 4);
  w.N = 20;
  const auto slots = static_cast<size_t>(w.N * w.L * w.A);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  w.present.resize(slots);
  w.previous_input.resize(slots);
  w.previous_layer.resize(slots);
  w.V_next.assign(slots, -7.0);
  w.choice_input.assign(slots, -3);
  w.choice_layer.assign(slots, -3);
  for (size_t s = 0; s < slots; ++s) {
    w.present[s] = rng() % 5 != 0;
    w.previous_input[s] = static_cast<std::int32_t>(rng() % static_cast<unsigned>(w.M + 1)) - 1;
    w.previous_layer[s] = static_cast<std::int32_t>(rng() % static_cast<unsigned>(w.L));
  }
  c.layers.num_layers = w.L;
  c.layers.switching = fixed ? SwitchingMode::fixed : SwitchingMode::optimal;
  c.layers.fixed_next.assign(static_cast<size_t>(w.L), std::vector<std::int8_t>(static_cast<size_t>(w.N)));
  for (auto& row : c.layers.fixed_next)
    for (auto& j : row) j = static_cast<std::int8_t>(rng() % static_cast<unsigned>(w.L));  // −1 only where no layer is
  // Costs from a few values (ties between layers), some of them negative (the upper operator).
  const double costs[] = {0.0, 0.01, -0.002, 0.01, 1.5};
  c.delta.resize(w.L, w.L);
  for (int i = 0; i < w.L; ++i)
    for (int j = 0; j < w.L; ++j) c.delta(i, j) = costs[rng() % 5];
  return c;
}

// Input 0 with random expectations (the sweep's first), then inputs 1 … M−1 with zeros,
// folded by `zero_fold` or by fold_candidates.
void run_sweep(FoldCase& c, bool zero_fold, double slack, std::uint32_t seed) {
  dp::Workspace& w = c.w;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  w.best.assign(w.V_next.size(), -1.0);
  std::vector<double> acc(static_cast<size_t>(w.L * w.A));
  for (std::int64_t cell = 0; cell < w.N; ++cell) {
    double* best = w.best.data() + w.at(cell, 0, 0);
    for (auto& e : acc) e = rng() % 3 == 0 ? 0.0 : unit(rng);
    dp::fold_candidates(w, cell, 0, acc.data(), slack, c.delta, c.layers, false, best);
    for (int u = 1; u < w.M; ++u) {
      if (zero_fold)
        dp::fold_zero_candidates(w, cell, u, slack, c.delta, c.layers, best);
      else
        dp::fold_candidates(w, cell, u, nullptr, slack, c.delta, c.layers, false, best);
    }
  }
}

TEST(FoldZero, SameChoicesAndValuesAsTheFullFold) {
  std::mt19937 rng(34);
  int incumbent_wins = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const bool fixed = trial % 3 == 0;
    const double slack = trial % 2 ? 1e-9 : -1e-9;  // the lower and the upper operator's sign
    FoldCase full = random_case(rng, fixed);
    FoldCase zero = full;
    const auto seed = static_cast<std::uint32_t>(rng());
    run_sweep(full, false, slack, seed);
    run_sweep(zero, true, slack, seed);
    ASSERT_EQ(full.w.choice_input, zero.w.choice_input) << "trial " << trial;
    ASSERT_EQ(full.w.choice_layer, zero.w.choice_layer) << "trial " << trial;
    ASSERT_EQ(full.w.V_next, zero.w.V_next) << "trial " << trial;
    ASSERT_EQ(full.w.best, zero.w.best) << "trial " << trial;
    for (size_t s = 0; s < full.w.choice_input.size(); ++s) incumbent_wins += full.w.choice_input[s] > 0;
  }
  EXPECT_GT(incumbent_wins, 100);  // the zero inputs won ties often enough to test the rule
}

TEST(FoldZero, AllZeroSeesEitherSign) {
  const double a[] = {0.0, -0.0, 0.0};
  const double b[] = {0.0, 1e-300, 0.0};
  EXPECT_TRUE(dp::all_zero(a, 3));
  EXPECT_FALSE(dp::all_zero(b, 3));
}

}  // namespace
}  // namespace mlsr
