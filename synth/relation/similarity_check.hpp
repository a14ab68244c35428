// The independent re-check of one pair's certificate (SPEC §5, paper appendix).
//
// Input: the grid-frame system (A, Bw, g), a weighting matrix D, ε_i, ε_j and a
// candidate (F, λ, r). Output: pass/fail with the worst values found.
// It never uses the SDP solver: with Eigen it checks that D is symmetric
// positive definite, 0 < λ < α², the minimum eigenvalue of the input-bound
// block and of the contraction block for every one of the 2ⁿ vertices β of B
// (not only the representatives the SDP used) is ≥ −(rounding slack), and the
// two implications of the appendix on sampled points x of the boundary
// {x : xᵀDx = ε_i²} (a seeded sample plus ± the principal axes):
//   ‖F x‖ ≤ r                           (input bound)
//   ‖(A + Bw F) x − β‖_D ≤ α ε_i  ∀β      (contraction).
// The LMIs are the certificate (they imply the implications on the whole
// ellipsoid); the sampled implications guard against a wrong LMI assembly.
// The rounding slack of each block is block_eigen's: 64·s·u·‖block‖_F, with s the block's
// own size (n + p for the input-bound block, 2n + 1 for the contraction block, not the state
// dimension n), u = 2⁻⁵³ the unit roundoff and the Frobenius norm of the block; below it an
// eigenvalue cannot be told from 0 in double precision. The sampled implications pass up to a
// relative 1e-9 (sample_tolerance in similarity_check.cpp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "synth/relation/similarity.hpp"

namespace mlsr {

struct PairCheck {
  bool passed = false;
  double min_eigenvalue_input = 0.0;        // of [[D/ε², Fᵀ], [F, r² I]]
  double min_eigenvalue_contraction = 0.0;  // worst over all vertices
  double worst_input_ratio = 0.0;           // max ‖F x‖ / r over the samples
  double worst_contraction_ratio = 0.0;     // max ‖(A+BwF)x − β‖_D / (α ε_i)
  std::string reason;                       // empty when passed
};

// λ_min of a symmetric block and the rounding slack 64·s·u·‖block‖_F below which a
// negative eigenvalue cannot be told from 0 in double precision (the rule every LMI
// re-check of mlsr uses).
struct BlockEigen {
  double min_eigenvalue;
  double slack;
};
BlockEigen block_eigen(const Eigen::MatrixXd& block);

// The 2ⁿ vertices of box[−g/2, g/2] as columns (duplicates removed where g_d = 0).
Eigen::MatrixXd deviation_vertices(const Eigen::VectorXd& cell_widths);

// The representatives of ±β among those vertices: the sign of the first non-degenerate
// coordinate fixed to + (one LMI block per pair ±β suffices: congruence with diag(I, −1, I)).
std::vector<Eigen::VectorXd> representative_vertices(const Eigen::VectorXd& cell_widths);

// The λ-LMI certificate of ellipsoid invariance, the one implementation used by the grid
// pairs (check_pair) and R_r (check_reduced_relation): for every column v of `shifts`
//   [[λ D, 0, Mᵀ D], [0, corner, vᵀ D], [D M, D v, D]] ⪰ 0   (λ_min ≥ −block_eigen's slack)
// (with corner = ε_to² − λ ε_from² it says eᵀDe ≤ ε_from² ⇒ ‖M e + v‖_D ≤ ε_to), and on every
// boundary point e: ‖M e + v‖_D ≤ target·(1 + 1e-9) for every v (the implication, sampled).
struct InvarianceCheck {
  bool passed = false;
  double min_eigenvalue = 0.0;  // worst over the shifts
  double worst_ratio = 0.0;     // max ‖M e + v‖_D / target over the boundary points
  std::string reason;           // empty when passed
};
InvarianceCheck check_ellipsoid_invariance(const Eigen::MatrixXd& D, const Eigen::MatrixXd& M,
                                           const Eigen::MatrixXd& shifts, double lambda, double corner,
                                           double target, const std::vector<Eigen::VectorXd>& boundary_points);

// Points e = ε L⁻ᵀ u of the boundary {eᵀ D e = ε²} (D = L Lᵀ): u = ±e_k for every axis, then the
// given `directions` (unit vectors), then `samples` seeded Gaussian directions, normalised.
std::vector<Eigen::VectorXd> ellipsoid_boundary_points(const Eigen::MatrixXd& D, double epsilon,
                                                       const std::vector<Eigen::VectorXd>& directions, int samples,
                                                       std::uint64_t seed);

PairCheck check_pair(const SimilarityInput& system, const Eigen::MatrixXd& D,
                     double epsilon_from, double epsilon_to, const Eigen::MatrixXd& F,
                     double lambda, double r, int boundary_samples = 256);

}  // namespace mlsr
