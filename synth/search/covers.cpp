// The layer search's covers: for each finer layer, the box of the cells where it pays off,
// kept when it costs less than cover_tolerance of the objective. See search_state.hpp.
#include <algorithm>
#include <limits>

#include "synth/search/search_state.hpp"

namespace mlsr::layer_search {

// For each finer layer k ≥ 2 of the best configuration: the cells where its
// value exceeds every coarser layer's (for some active DFA state) — where
// it pays off — as a box (bounding box of their centres, state frame).
// Needs the best configuration's DP in base_.
std::optional<Box> Search::payoff_cover(int k) const {
  const RobustDpResult& dp = base_.dp;
  const Eigen::MatrixXd centers = base_.grid.centers();
  const int n = base_.grid.dim();
  Eigen::VectorXd lo = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  Eigen::VectorXd hi = -lo;
  bool any = false;
  for (std::int64_t cell = 0; cell < dp.num_cells; ++cell) {
    bool pays = false;
    for (int q = 0; q < dp.num_states && !pays; ++q) {
      if (!base_.layers.present(k, cell, q)) continue;
      double coarser = 0.0;
      for (int i = 0; i < k; ++i)
        if (base_.layers.present(i, cell, q)) coarser = std::max(coarser, dp.value[static_cast<size_t>(dp.index(i, q, cell))]);
      pays = dp.value[static_cast<size_t>(dp.index(k, q, cell))] > coarser + 1e-9;
    }
    if (!pays) continue;
    const Eigen::VectorXd x = base_.model.to_state_frame(centers.row(cell).transpose());
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
    any = true;
  }
  if (!any) return std::nullopt;
  const double pad = 0.25 * base_.grid.widths.minCoeff();
  return Box{lo.array() - pad, hi.array() + pad};
}

void Search::choose_covers(Candidate& best, double& best_objective) {
  if (best.epsilon.size() < 2 || budget_left_for_one() <= 0) return;
  // Re-run the best (full covers) to have its DP at hand (it is not kept between evaluations).
  const auto o = evaluate(best, "cover");
  if (!o) return;
  best_objective = std::max(best_objective, *o);
  std::vector<std::optional<Box>> covers(best.epsilon.size());
  for (size_t k = 1; k < best.epsilon.size(); ++k) covers[k] = payoff_cover(static_cast<int>(k));
  for (size_t k = 1; k < best.epsilon.size(); ++k) {
    if (!covers[k] || budget_left_for_one() <= 0) continue;
    Candidate c = best;
    c.cover[k] = covers[k];
    const auto value = evaluate(c, "cover");
    if (value && *value >= best_objective - cover_tolerance) {
      best = c;
      best_objective = std::max(best_objective, *value);
    }
  }
}

}  // namespace mlsr::layer_search
