#include "common/model.hpp"

#include <cmath>
#include <sstream>

#include "common/error.hpp"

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
  for (Eigen::Index d = 0; d < n; ++d) {
    if (!(variances(d) > 1e-12 * scale)) {
      std::ostringstream s;
      s << "the normalised noise covariance Bw Σ Bwᵀ is singular (variance " << variances(d)
        << " along grid direction " << d
        << "); expected Bw with full row rank n = " << n
        << " so that every state coordinate is noisy (singular noise is not supported yet)";
      throw Error(s.str());
    }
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
