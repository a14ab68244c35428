// The smallest invariant ellipsoid with a state-feedback gain: the one quantifier of the
// ellipsoid relations whose gain K is optimised (R_r of SPEC §12, and the grid layers' interface
// u = û + K (x − x̂) with feedback = "optimised", SPEC §15).
//
// Problem: e⁺ = (A + B K) e + v with v in the convex hull of `vertices` (columns, already
// scaled to unit size by the caller). In X = ε² D⁻¹ (the ellipsoid {eᵀ X⁻¹ e ≤ 1}) and
// Y = K X the λ-LMI of SPEC §5 with α = 1 is linear for fixed λ ∈ (0, 1):
//   [[λ X, 0, (A X + B Y)ᵀ], [0, 1 − λ, vᵀ], [A X + B Y, v, X]] ⪰ μ I    for every vertex v,
//   [[k_a², Y_a], [Y_aᵀ, X]] ⪰ μ I  (max over the ellipsoid of |K_a e| ≤ k_a; k_a = +∞: none),
//   κ I − X ⪰ 0 (κ = 10³, keeps unobserved directions bounded),
// minimising t with t I − C X Cᵀ ⪰ μ I (t = the squared output radius).
// invariant_ellipsoid_at solves one λ (μ the back-off margin); invariant_ellipsoid_search
// evaluates λ on lambda_grid points of (0, 1), refines the best by golden section and returns
// every evaluated candidate sorted by objective (stable). Only converged solver points with
// X ≻ 0 count (has_point). Nothing here is a guarantee: callers turn a candidate into
// (D, K, ε) and re-check it independently of the solver (check_reduced_relation, check_pair).
#pragma once

#include <limits>
#include <vector>

#include <Eigen/Dense>

namespace mlsr {

struct InvariantEllipsoidProblem {
  Eigen::MatrixXd A, B, C;
  Eigen::MatrixXd vertices;  // n × V, unit scale
  Eigen::VectorXd excursion;  // m: the largest |K_a e| on the ellipsoid, in the vertices' units
  int lambda_grid = 24;
  int golden_iterations = 12;
};

struct EllipsoidCandidate {
  bool has_point = false;
  double lambda = 0.0, objective = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd X, Y;  // the vertices' units
};

EllipsoidCandidate invariant_ellipsoid_at(const InvariantEllipsoidProblem& problem, double lambda, double margin);

// The λ search at margin μ; `sdp_solves` counts the SDPs. Empty best (no has_point): infeasible for every λ.
std::vector<EllipsoidCandidate> invariant_ellipsoid_search(const InvariantEllipsoidProblem& problem, double margin,
                                                           int& sdp_solves);

}  // namespace mlsr
