// Similarity quantification for multi-layered simulation relations
// (SPEC §5; paper Lemma 1 and its appendix).
//
// Inputs: the grid-frame error dynamics x_Δ⁺ = (A + Bw F) x_Δ − β with noise
// normalised to N(0, I), the output map C, the cell widths g (β ∈ B =
// box[−g/2, g/2]) and the layers ε_1 > ε_2 > … > 0. Relations are
// R_i = {‖x − x̂‖_D ≤ ε_i} with one D shared by all layers.
// Outputs: D, and for every pair (i, j) (row = from-layer i, column = to-layer
// j, α_ij = ε_j/ε_i) a shift gain F_ij, λ_ij ∈ (0, α²) and r_ij such that
//   [[D/ε_i², Fᵀ], [F, r² I]] ⪰ 0   and, for every vertex β of B,
//   [[λ D, 0, (A + Bw F)ᵀ D], [0, (α² − λ) ε_i², βᵀ D], [D (A + Bw F), D β, D]] ⪰ 0,
// and δ_ij = 1 − 2Φ(−r_ij/2).
// Guarantees: every reported (F, λ, r) has passed check_pair (similarity_check.hpp):
// the LMIs hold at the reported r, re-checked with Eigen independently of the
// solver, and the two implications of the appendix hold on sampled boundary
// points. r is backed off (slightly enlarged) so that the checks pass; a larger
// r only enlarges δ, so δ stays a valid bound. A pair without such a point is
// infeasible: δ = 1 and a warning. C'C ⪯ D always holds for the returned D.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/spec/problem.hpp"
#include "common/spec/relation.hpp"

namespace mlsr {

struct SimilarityInput {
  Eigen::MatrixXd A, Bw, C;           // grid frame, noise already normalised to N(0,I)
  Eigen::VectorXd cell_widths;        // w: deviation set B = box[-w/2, w/2] (w = g; 2g for the snapped abstraction)
  std::vector<double> epsilon;        // ε_1 > ε_2 > ... > 0
  std::optional<Eigen::MatrixXd> D;   // fixed D (grid frame) or computed
  int lambda_grid = 100;
  // SPEC §15: the shape of the unit error set S; a box's half-widths w (grid frame), given
  // or computed (similarity_box.hpp). The ellipsoid is this file's; the box similarity_box's.
  RelationShape shape = RelationShape::ellipsoid;
  std::optional<Eigen::VectorXd> box;
  // SPEC §15 interface u = û + K (x − x̂): none (K = 0, the default), given (K, m×n, grid frame,
  // every pair) or optimised (K_ij a variable of the box pair). B: grid frame (n×m), needed with
  // feedback; margin (m): max_{e ∈ ε_i S} |(K e)_m| ≤ margin_m (similarity_interface.hpp).
  FeedbackMode feedback = FeedbackMode::none;
  Eigen::MatrixXd B, K;
  Eigen::VectorXd margin;
};

struct LayerSimilarity {
  // The relation value of the layers: their shared unit error set S (shape, and the ellipsoid's
  // D or the box's half-widths w; grid frame). With the gains K below it is the relation.
  ErrorSet set;
  // L×L, row = from-layer i, column = to-layer j. Infeasible pairs: δ = 1,
  // r = +∞, λ = 0, F = 0.
  Eigen::MatrixXd delta, r, lambda;
  std::vector<std::vector<Eigen::MatrixXd>> F;  // F[i][j]: p×n
  std::vector<std::vector<Eigen::MatrixXd>> K;  // K[i][j]: m×n with feedback; empty without
  std::vector<std::string> warnings;          // e.g. infeasible pairs
};

// How λ is searched for a pair with D fixed. With D fixed the LMIs are jointly
// linear in (F, λ, r²), so `joint` optimises λ exactly in one SDP; `grid`
// evaluates lambda_grid values in (0, α²) and refines the best one by golden
// section (r(λ) is convex for fixed D). `automatic` = joint, falling back to
// grid when the joint SDP gives no point that passes its re-check (including
// when CSDP claims infeasibility: the grid double-checks the claim).
enum class LambdaSearch { automatic, joint, grid };

struct PairSimilarity {
  bool feasible = false;
  double delta = 1.0;    // 1 when infeasible
  double r = 0.0;        // the backed-off radius; meaningless when infeasible
  double lambda = 0.0;
  Eigen::MatrixXd F;     // p×n; zero when infeasible
  Eigen::MatrixXd K;     // m×n interface gain (box pairs with feedback = optimised); empty otherwise
  std::string failure;   // why infeasible (empty when feasible)
  int sdp_solves = 0;    // SDPs solved for this pair
};

// δ = 1 − 2Φ(−r/2), the total-variation distance of N(0, I) and N(γ, I) with
// ‖γ‖ = r; rounded up by a few ulps so that it is never below the exact value (exactly 0
// at r = 0).
double delta_from_r(double r);

// Throws mlsr::Error naming the sizes when A, Bw, C, g, ε or D are malformed:
// sizes, non-finite values, ε not strictly decreasing or not positive, g < 0,
// D not symmetric positive definite, C'C ⪯ D violated by a given D,
// lambda_grid < 1.
void validate_similarity_input(const SimilarityInput& input);

// output_condition_ratio(C, D), the largest eigenvalue of the pencil (C'C, D), is the
// relation's (common/spec/relation.hpp), with its one acceptance rule.

// One pair with D fixed: the smallest r (over F and λ ∈ (0, α²)) that passes
// check_pair, α = epsilon_to / epsilon_from. Uses system.A, Bw, cell_widths
// and lambda_grid (system.epsilon and system.D are ignored).
PairSimilarity quantify_pair(const SimilarityInput& system, const Eigen::MatrixXd& D,
                             double epsilon_from, double epsilon_to,
                             LambdaSearch search = LambdaSearch::automatic);

// D from the self-pair i = j with D⁻¹ free (minimising r there, λ searched on
// system.lambda_grid points in (0, 1) and refined), subject to C'C ⪯ D. The
// result is symmetric positive definite and satisfies C'C ⪯ D exactly (scaled up
// if the solver's point misses it by rounding). Throws mlsr::Error (bad_input)
// when no such D is found.
Eigen::MatrixXd compute_weighting_matrix(const SimilarityInput& system, double epsilon);

// Everything of SPEC §5: D (given or computed from layer 1's self-pair), then
// every pair with that D. With input.shape = box: quantify_box_layers (similarity_box.hpp).
LayerSimilarity quantify_layers(const SimilarityInput& input);

// The table of the layers with the unit error set `set` (input.D is ignored) and each pair taken
// from `pair(ε_from, ε_to)`, which must return that set's pair, e.g. quantify_pair(input, set.D,
// ε_from, ε_to) (e.g. from a cache: the layer search evaluates many layer sets that share pairs).
LayerSimilarity assemble_layers(const SimilarityInput& input, const ErrorSet& set,
                                const std::function<PairSimilarity(double, double)>& pair);

}  // namespace mlsr
