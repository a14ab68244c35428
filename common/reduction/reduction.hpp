// The reduced model M_r of a full model M and the numbers of the reduced-order
// relation R_r between them (SPEC §12; docs/reduction.md).
//
// Input: the full model (ModelSpec, user frame) and the [reduction] table: an
// embedding x ≈ P x_r + c with P ∈ ℝ^{n×r} of full column rank (given, or chosen
// by balanced truncation from `dimension = r`) and an offset c (given, or the
// equilibrium of the mid-range input).
// Output (ReducedModel), with the full noise normalised to w ~ N(0, I_p) (SPEC §2):
//   A_r = P⁺AP, B_r = P⁺B, a_r = P⁺(a + Ac − c), Bw_r = P⁺Bw, C_r = CP, output offset Cc,
//   Q = the least-squares solution of AP + BQ ≈ PA_r (Q = −B⁺(AP − PA_r)),
//   noise_factor S_r (r×r, lower triangular) with S_r S_rᵀ = Bw_r Bw_rᵀ: the grid of x_r
//   is built for x_r⁺ = A_r x_r + B_r u_r + a_r + S_r v, v ~ N(0, I_r), which has the same
//   law as x_r⁺ = … + Bw_r w; a realised v is S_r⁻¹ P⁺ ν with ν the realised state noise.
// The reduced noise covariance must be regular (the grid of x_r needs it); the full one
// may be singular. Every failure is an Error naming the [reduction] key.
//
// ReducedRelation holds S_r (D_r or w_r), ε_r, δ_r, K_r and the data of the disturbance set; it is
// computed by synth/relation/reduced_relation.hpp and stored in the policy file's /reduction group.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Dense>

#include "common/spec/box.hpp"
#include "common/spec/relation.hpp"
#include "common/spec/reduction_spec.hpp"

namespace mlsr {

struct ModelSpec;
struct Problem;

struct ReducedModel {
  // The full model, noise normalised (w ~ N(0, I_p)), user frame.
  Eigen::MatrixXd A, B, C, Bw;
  Eigen::VectorXd a;
  // The embedding.
  Eigen::MatrixXd P, P_pinv;  // n×r, r×n
  Eigen::VectorXd c;          // n
  std::string method;         // "given" or "balanced truncation"
  // The reduced model (x_r frame).
  Eigen::MatrixXd A_r, B_r, C_r, Bw_r, noise_factor;
  Eigen::VectorXd a_r, output_offset;
  Eigen::MatrixXd Q;  // m×r
  // Terms of the error dynamics e⁺ = (A + B K_r) e + d (SPEC §12):
  //   d = state_mismatch x_r + input_mismatch u_r + constant_mismatch + truncated_noise w.
  Eigen::MatrixXd state_mismatch;      // AP + BQ − PA_r (n×r)
  Eigen::MatrixXd input_mismatch;      // B − PB_r (n×m)
  Eigen::VectorXd constant_mismatch;   // (I − PP⁺)(a + Ac − c)
  Eigen::MatrixXd truncated_noise;     // (I − PP⁺)Bw (n×p)

  int full_dim() const { return static_cast<int>(A.rows()); }
  int reduced_dim() const { return static_cast<int>(P.cols()); }
  Eigen::VectorXd reduce(const Eigen::VectorXd& x) const { return P_pinv * (x - c); }
  Eigen::VectorXd embed(const Eigen::VectorXd& x_r) const { return P * x_r + c; }
};

// Builds M_r. `input_space` is U (its midpoint is the input of the automatic offset).
// `source` prefixes error messages (the problem file path).
ReducedModel make_reduced_model(const ModelSpec& full, const ReductionSpec& spec, const Box& input_space,
                                const std::string& source = "<problem>");

// The reduced model as a model specification for the grid of x_r: A_r, B_r, C_r,
// Bw = S_r, offset a_r, w ~ N(0, I_r). Outputs are C_r x_r (add output_offset for y).
ModelSpec reduced_model_spec(const ReducedModel& model);

// The problem of the grid of x_r: `problem` with model = reduced_model_spec(model), the
// regions shifted by −Cc (C_r x_r + Cc ∈ region ⇔ C_r x_r ∈ region − Cc), initial_state
// and verify.initial_states reduced by P⁺(x0 − c), and no [reduction].
Problem reduced_grid_problem(const Problem& problem, const ReducedModel& model);

// The reduced-order relation R_r = {(x_r, x) : e ∈ ε S}, e = x − P x_r − c, S the unit error
// set of common/spec/relation.hpp (ellipsoid {eᵀ D e ≤ 1} or box {|e_k| ≤ w_k}), and how it was
// obtained. The disturbance set of d is the zonotope
//   d ∈ centre + generators · [−1, 1]^g,
// the truncated Gaussian part is G = {truncation_basis · s : |s_l| ≤ truncation_radius}
// with P((I − PP⁺)Bw w ∉ G) = δ (exact: the coordinates s are independent standard normals).
struct ReducedRelation {
  // The relation's unit error set S_r (one membership rule, output set and input excursion):
  // an ellipsoid's D_r (n×n, D_r ⪰ CᵀC) or a box's w (n, w > 0, Σ_l |C_kl| w_l ≤ 1).
  ErrorSet set;
  double epsilon = 0.0;      // ε_r (0: R_r = {e = 0}, the reduction is exact)
  double delta = 0.0;        // δ_r
  double lambda = 0.0;       // of the invariance LMI (ellipsoid; 0 for a box)
  Eigen::MatrixXd K;         // K_r (m×n)
  Eigen::VectorXd centre;    // of the disturbance zonotope (n)
  Eigen::MatrixXd generators;         // n×g
  Eigen::MatrixXd truncation_basis;   // n×k: columns U_l σ_l of (I − PP⁺)Bw = U Σ Vᵀ
  double truncation_radius = 0.0;     // z
  Eigen::VectorXd reduced_lower, reduced_upper;  // the box of x_r the vertices cover
  Eigen::VectorXd input_lower, input_upper;      // the box of u_r the vertices cover
  int sdp_solves = 0;
};

// e ∈ R_r (e ∈ ε S by the relation's one membership rule), with a rounding allowance of 1e-10 relative to the size of the
// state (so that the exact case ε_r = 0 accepts an e that is 0 up to rounding). Also the
// squared gauge ‖e‖²_S as `distance2` for statistics.
bool in_reduced_relation(const ReducedRelation& relation, const Eigen::VectorXd& e, double state_scale,
                         double* distance2 = nullptr);

// What the policy file's /reduction group holds (docs/policy-format.md): the reduced model,
// the relation, the grid layers' own δ_ij (the DP used δ_ij + δ_r) and the actuator box U
// (Û lies in U shrunk by the interface's worst case, so u = u_r + Q x_r + K_r e ∈ U while
// both relations hold).
struct ReductionRecord {
  ReducedModel model;
  ReducedRelation relation;
  Eigen::MatrixXd grid_delta;                // L×L
  Eigen::VectorXd input_lower, input_upper;  // U
  double cover_epsilon = 0.0;                // the largest grid-layer ε the relation's box covers
  ErrorSet cover_set;                        // with this unit error set (the grid layers', grid frame)
};

// Composition of the grid layers with R_r (SPEC §12, §15), the one place of the rule:
// - output precision: the output set of grid layer i (C_r(ε_i S), grid_set) ⊕ that of R_r
//   (C(ε_r S_r)); without a relation the grid set itself;
// - per-step failure: min(1, δ_ij + δ_r) (union bound); without a relation δ_ij.
OutputSet composed_output_set(const OutputSet& grid_set, const ReducedRelation* relation, const Eigen::MatrixXd& C);
Eigen::MatrixXd composed_delta(const Eigen::MatrixXd& grid_delta, const ReducedRelation* relation);

// δ_r = P(some |s_l| > z) = 1 − (1 − 2Φ(−z))^k for k independent standard normals,
// rounded up. 0 when k = 0.
double truncation_probability(double radius, int k);
// The smallest z (to a relative 1e-10, on the safe side) with truncation_probability(z, k) ≤ budget.
double truncation_radius_for(double budget, int k);

}  // namespace mlsr
