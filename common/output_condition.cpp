#include "common/output_condition.hpp"

#include <sstream>

namespace mlsr {

std::string output_condition_violation(const Eigen::MatrixXd& C, const Eigen::MatrixXd& D) {
  if (D.rows() != D.cols() || D.rows() != C.cols()) return "does not match the state dimension of C";
  if (!D.allFinite() || (D - D.transpose()).norm() > 1e-12 * D.norm()) return "is not symmetric";
  const Eigen::LLT<Eigen::MatrixXd> cholesky(D);
  if (cholesky.info() != Eigen::Success) return "is not positive definite";
  if (C.rows() == 0) return "";
  const Eigen::MatrixXd M = cholesky.matrixL().solve(C.transpose());
  const double sigma = Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()(0);
  const double ratio = sigma * sigma;
  if (ratio <= 1.0 + 1e-9) return "";
  std::ostringstream s;
  s.precision(17);
  s << "violates CᵀC ⪯ D: λ_max(CᵀC, D) = " << ratio << ", expected ≤ 1";
  return s.str();
}

}  // namespace mlsr
