// The ε–δ curve's cheap score (curve_score.hpp).
#include "synth/search/curve_score.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>

#include "common/logic/decision_depth.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr::layer_search {

int score_steps(const Problem& p) {
  const std::optional<int> depth = decision_depth(problem_dfa(p));
  return depth ? *depth : static_cast<int>(std::min<std::int64_t>(p.verify.horizon, 1 << 30));
}

double label_kept(const Problem& p, const Eigen::VectorXd& radii) {
  // With [reduction], [state_space] is the grid of x_r while C maps the full state: no output
  // box of X to shrink here, so the score is (1 − δ)^T alone (it only orders candidates).
  if (p.model.C.cols() != p.state_space.lower.size()) return 1.0;
  const Eigen::VectorXd mid = 0.5 * (p.state_space.lower + p.state_space.upper);
  const Eigen::VectorXd half = 0.5 * (p.state_space.upper - p.state_space.lower);
  const Eigen::VectorXd y_mid = p.model.C * mid, y_half = p.model.C.cwiseAbs() * half;
  double kept = 1.0;
  for (const Region& region : p.regions)
    for (Eigen::Index k = 0; k < y_mid.size() && k < radii.size(); ++k) {
      const double y_lo = y_mid(k) - y_half(k), y_hi = y_mid(k) + y_half(k);
      const double width = std::min(region.box.upper(k), y_hi) - std::max(region.box.lower(k), y_lo);
      if (!(width > 0.0)) continue;  // the region misses X's outputs on this axis: nothing to shrink
      const double left = std::min(region.box.upper(k) - radii(k), y_hi) - std::max(region.box.lower(k) + radii(k), y_lo);
      kept *= std::max(0.0, left) / width;
    }
  return kept;
}

double curve_point_score(const Problem& p, double epsilon, double delta, const Eigen::VectorXd& radii_per_unit_epsilon,
                         int steps) {
  return std::pow(std::max(0.0, 1.0 - delta), steps) * label_kept(p, epsilon * radii_per_unit_epsilon);
}

}  // namespace mlsr::layer_search
