// The layer search's refinement of a layer set's ε: a hill-climb over the label breakpoints,
// then a coordinate search on log ε. See search_state.hpp.
#include <algorithm>
#include <cmath>

#include "synth/search/search_state.hpp"

namespace mlsr::layer_search {
namespace {

// Refinement stops when the relative ε step is below this.
constexpr double refine_min_step = 0.005;

}  // namespace

// Layer k of `best` moved to `epsilon`, evaluated when it keeps ε_1 > … > ε_N and
// ε_low ≤ ε ≤ ε_high; kept (true) when it improves the objective.
bool Search::try_refined_layer(Candidate& best, double& best_objective, size_t k, double epsilon) {
  if (epsilon < result_.epsilon_low || epsilon > result_.epsilon_high) return false;
  if (k > 0 && !(epsilon < best.epsilon[k - 1])) return false;
  if (k + 1 < best.epsilon.size() && !(epsilon > best.epsilon[k + 1])) return false;
  Candidate c = best;
  c.epsilon[k] = epsilon;
  const auto o = evaluate(c, "refine");
  if (!(o && *o > best_objective + 1e-12)) return false;
  best_objective = *o;
  best = c;
  return true;
}

// Coordinate search on log ε: try ε_k·(1 ± h), keep improvements, halve h.
void Search::refine(Candidate& best, double& best_objective) {
  const int points = std::max(2, options_.sweep_points);
  double h = 0.5 * (std::pow(result_.epsilon_high / result_.epsilon_low, 1.0 / (points - 1)) - 1.0);
  // First the label breakpoints next to each ε (where the bound jumps): a hill-climb that
  // moves a layer to the next breakpoint above or below while that improves the objective.
  for (size_t k = 0; k < best.epsilon.size(); ++k) {
    for (bool moved = true; moved;) {
      moved = false;
      const auto below = std::find_if(breakpoints_.begin(), breakpoints_.end(), [&](double b) { return b < best.epsilon[k] * (1.0 - 1e-9); });
      const auto above = std::find_if(breakpoints_.rbegin(), breakpoints_.rend(), [&](double b) { return b > best.epsilon[k] * (1.0 + 1e-9); });
      std::vector<double> tries;
      if (below != breakpoints_.end()) tries.push_back(*below);
      if (above != breakpoints_.rend()) tries.push_back(*above);
      for (double epsilon : tries) {
        if (budget_left_for_one() <= 0) return;
        if (try_refined_layer(best, best_objective, k, epsilon)) {
          moved = true;
          break;
        }
      }
    }
  }
  while (h >= refine_min_step) {
    bool improved = false;
    for (size_t k = 0; k < best.epsilon.size(); ++k) {
      for (double sign : {+1.0, -1.0}) {
        if (budget_left_for_one() <= 0) return;
        if (try_refined_layer(best, best_objective, k, best.epsilon[k] * (1.0 + sign * h))) {
          improved = true;
          break;
        }
      }
    }
    if (!improved) h *= 0.5;
  }
}

}  // namespace mlsr::layer_search
