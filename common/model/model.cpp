#include "common/model/model.hpp"

#include <cmath>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr {

void normalise_noise(const ModelSpec& spec, Eigen::MatrixXd& Bw, Eigen::VectorXd& offset) {
  // w = μ + S v with v ~ N(0, I) and Σ = S Sᵀ: Bw w = Bw μ + (Bw S) v. The mean
  // shift uses the original Bw, the scaling the Cholesky factor (not Σ itself).
  Eigen::LLT<Eigen::MatrixXd> llt(spec.noise_cov);
  if (llt.info() != Eigen::Success)
    throw Error("model.noise_cov is not positive definite; expected a symmetric positive definite covariance");
  const Eigen::MatrixXd S = llt.matrixL();
  offset = spec.offset + spec.Bw * spec.noise_mean;
  Bw = spec.Bw * S;
}

LinearModel make_linear_model(const ModelSpec& spec) {
  LinearModel m;
  Eigen::MatrixXd Bw;
  Eigen::VectorXd offset;
  normalise_noise(spec, Bw, offset);
  const Eigen::Index n = spec.A.rows();

  const Eigen::MatrixXd cov = Bw * Bw.transpose();
  const double scale = std::max(cov.cwiseAbs().maxCoeff(), 1e-300);
  const Eigen::MatrixXd off_diagonal = cov - Eigen::MatrixXd(cov.diagonal().asDiagonal());
  m.rotated = off_diagonal.cwiseAbs().maxCoeff() > 1e-14 * scale;
  Eigen::VectorXd variances;
  if (m.rotated) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
    m.frame = eig.eigenvectors();
    variances = eig.eigenvalues();
  } else {
    m.frame = Eigen::MatrixXd::Identity(n, n);
    variances = cov.diagonal();
  }
  // A coordinate without noise would make the cell masses degenerate (0/1
  // step functions); the exact Gaussian abstraction needs a regular covariance.
  Eigen::Index rank = 0;
  for (Eigen::Index d = 0; d < n; ++d) rank += variances(d) > 1e-12 * scale ? 1 : 0;
  if (rank < n) {
    std::ostringstream s;
    s << "model.Bw, model.noise_cov: the normalised noise covariance Bw Σ Bwᵀ is singular (rank " << rank
      << " of n = " << n << "; smallest variance " << variances.minCoeff() << ")";
    std::string silent;
    for (Eigen::Index r = 0; r < n; ++r)
      if (Bw.row(r).cwiseAbs().maxCoeff() == 0.0) silent += (silent.empty() ? "x" : ", x") + std::to_string(r + 1);
    if (!silent.empty()) s << "; no noise reaches " << silent << " (zero rows of model.Bw)";
    s << ". A grid abstraction needs noise in every state direction. What would work: a [reduction] section "
         "(SPEC §12) that grids a reduced model whose noise covariance is regular, or a model.Bw of full row rank "
      << n << " if the system really has noise in every coordinate";
    throw Error(s.str());
  }
  const Eigen::MatrixXd& R = m.frame;
  m.A = R.transpose() * spec.A * R;
  m.B = R.transpose() * spec.B;
  m.C = spec.C * R;
  m.Bw = R.transpose() * Bw;
  m.offset = R.transpose() * offset;
  m.noise_std = variances.cwiseSqrt();
  return m;
}

}  // namespace mlsr
