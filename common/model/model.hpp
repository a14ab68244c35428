// The LTI model after noise normalisation, expressed in the grid frame (SPEC §2–3).
//
// Input: a validated ModelSpec. Output: matrices such that, in grid-frame
// coordinates z = Rᵀ x (R = `frame`, orthogonal),
//     z⁺ = A z + B u + offset + Bw w,   y = C z,   w ~ N(0, I_p),
// and the noise covariance Bw Bwᵀ is diagonal, equal to diag(noise_std²).
// Normalisation: Σ = S Sᵀ (Cholesky), Bw ← Bw S, offset ← a + Bw_original μ.
// When Bw Bwᵀ (after normalisation) is already diagonal, R = I and nothing is
// rotated; otherwise R holds its eigenvectors. A singular Bw Bwᵀ is refused.
#pragma once

#include <Eigen/Dense>

#include "common/spec/problem.hpp"

namespace mlsr {

struct LinearModel {
  Eigen::MatrixXd A, B, C, Bw;  // grid frame
  Eigen::VectorXd offset;       // grid frame
  Eigen::VectorXd noise_std;    // per grid-frame coordinate: sqrt of diag(Bw Bwᵀ)
  Eigen::MatrixXd frame;        // R: x = R z (identity when not rotated)
  bool rotated = false;

  int state_dim() const { return static_cast<int>(A.rows()); }
  int input_dim() const { return static_cast<int>(B.cols()); }
  int noise_dim() const { return static_cast<int>(Bw.cols()); }

  Eigen::VectorXd to_grid_frame(const Eigen::VectorXd& x) const { return frame.transpose() * x; }
  Eigen::VectorXd to_state_frame(const Eigen::VectorXd& z) const { return frame * z; }
};

// w ~ N(μ, Σ) → N(0, I) in the user's frame; no rotation. Exposed for tests.
void normalise_noise(const ModelSpec& spec, Eigen::MatrixXd& Bw, Eigen::VectorXd& offset);

LinearModel make_linear_model(const ModelSpec& spec);

}  // namespace mlsr
