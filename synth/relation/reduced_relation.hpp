// Quantification of the reduced-order relation R_r (SPEC §12, with the λ-LMI of §5).
//
// Input: a ReducedModel, the box of x_r the relation must cover (the grid's box,
// enlarged by the grid relation), the box of u_r (the hull of Û) and the δ_r budget.
// The error e = x − P x_r − c obeys e⁺ = (A + B K_r) e + d with d in the zonotope
//   centre + generators · [−1, 1]^g
// spanned by (AP + BQ − PA_r) x_r, (B − PB_r) u_r, the constant (I − PP⁺)(a + Ac − c) and
// the truncated Gaussian set G = {U_l σ_l s_l : |s_l| ≤ z} of (I − PP⁺)Bw w = U Σ Vᵀ w
// (s = Vᵀw are independent standard normals, so P(∉ G) = 1 − (1 − 2Φ(−z))^k exactly; z
// is the smallest radius within the budget; δ_r = 0 when (I − PP⁺)Bw = 0).
// Output: ε_r, D_r ⪰ CᵀC, K_r, λ such that for every vertex v of the zonotope
//   [[λ D, 0, (A + BK)ᵀ D], [0, (1 − λ) ε², vᵀ D], [D (A + BK), D v, D]] ⪰ 0,
// i.e. eᵀDe ≤ ε² ⇒ (e⁺)ᵀ D e⁺ ≤ ε² whenever d is in the zonotope. ε_r is minimised
// (the output bound sup ‖C e‖ over R_r): in X = ε² D⁻¹, Y = K X the LMIs are linear for
// fixed λ, minimise t with C X Cᵀ ⪯ t I; λ on a grid in (0, 1), refined by golden section.
// Generators far below rounding (relative 1e-12) are left out of the vertex set and
// covered instead by enlarging ε by ρ/(1 − κ) (ρ = their summed D-norm, κ = ‖A + BK‖_D < 1).
// Guarantee: the result has passed check_reduced_relation, which recomputes the
// zonotope from the model and boxes, and checks the LMI at every vertex with Eigen,
// independent of the solver (and sampled boundary points). Infeasible → Error naming
// the [reduction] keys and what would work.
#pragma once

#include <string>

#include <Eigen/Dense>

#include "common/spec/box.hpp"
#include "common/reduction/reduction.hpp"

namespace mlsr {

struct ReducedRelationOptions {
  int lambda_grid = 24;        // λ values on (0, 1) before the golden-section refinement
  // The largest |K_r,k e| over R_r as a share of U's half-width per input (an LMI
  // constraint, so that U shrunk by the interface keeps most of U); 0: no limit.
  double interface_share = 0.5;
  RelationShape shape = RelationShape::ellipsoid;  // box: quantify_reduced_box (reduced_relation_box.hpp)
  std::string source = "<problem>";  // prefixes error messages
};

// The disturbance zonotope for the given boxes and truncation radius. Generators
// below the rounding threshold go to `dropped` (n × g'), the others to `kept`.
struct DisturbanceZonotope {
  Eigen::VectorXd centre;
  Eigen::MatrixXd kept, dropped;
  int truncated_rank = 0;  // k, the number of Gaussian directions in G
  Eigen::MatrixXd truncation_basis;
  Eigen::MatrixXd vertices() const;  // n × 2^g (kept generators only)
};
DisturbanceZonotope disturbance_zonotope(const ReducedModel& model, const Box& reduced_box, const Box& input_box,
                                         double truncation_radius);

ReducedRelation quantify_reduced_relation(const ReducedModel& model, const Box& reduced_box, const Box& input_box,
                                          double truncation_budget, const ReducedRelationOptions& options = {});

struct ReducedRelationCheck {
  bool passed = false;
  double min_eigenvalue = 0.0;   // worst over the vertices
  double worst_ratio = 0.0;      // max ‖(A + BK) e + v‖_D / ε_core over boundary samples
  double core_epsilon = 0.0;     // ε minus the dropped generators' allowance
  std::string reason;
};

// Solver-independent re-check of a relation's claim (see the header comment); a box R_r is
// checked by check_reduced_box (reduced_relation_box.hpp).
ReducedRelationCheck check_reduced_relation(const ReducedModel& model, const ReducedRelation& relation,
                                            int boundary_samples = 256);

}  // namespace mlsr
