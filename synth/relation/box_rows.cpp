// box_row_sums. See box_rows.hpp.
#include "synth/relation/box_rows.hpp"

#include "common/core/rounding_slack.hpp"

namespace mlsr {

double box_sum_rounding(Eigen::Index n) { return 1.0 + 2.0 * static_cast<double>(n + 4) * unit_roundoff; }

Eigen::VectorXd box_row_sums(const Eigen::MatrixXd& M, const Eigen::MatrixXd& magnitude, Eigen::Index inner_terms,
                             double scale, const Eigen::VectorXd& widths, const Eigen::VectorXd& offset) {
  const Eigen::Index n = M.rows();
  const double gamma = 2.0 * static_cast<double>(inner_terms + 3) * unit_roundoff;
  const Eigen::MatrixXd M_bound = M.cwiseAbs() + gamma * magnitude;
  const double sum_rounding = box_sum_rounding(n);
  Eigen::VectorXd lhs(n);
  for (Eigen::Index k = 0; k < n; ++k) lhs(k) = (scale * M_bound.row(k).dot(widths) + offset(k)) * sum_rounding;
  return lhs;
}

}  // namespace mlsr
