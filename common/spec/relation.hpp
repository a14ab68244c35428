// A relation as one value (SPEC §15): R = {(x̂, x) : x − x̂ ∈ ε S} with a unit error set S
// that is an ellipsoid {eᵀ D e ≤ 1} (SPEC §5, §12) or a box {|e_k| ≤ w_k}. Every rule the
// guarantee depends on that involves the shape of S has its one implementation here:
//
// - gauge_squared(S, e):      ‖e‖²_S = eᵀ D e (ellipsoid) or max_k (e_k / w_k)² (box); e ∈ εS
//                             iff ‖e‖_S ≤ ε. Allocation-free (the verifier's hot loop).
// - within(S, g², ε, scale):  THE membership rule: g² ≤ ε²(1 + 1e-12) + allowance, the
//                             allowance ‖S‖·(1e-10·(1 + scale))² covering the rounding of an
//                             error e formed as a difference of states of size `scale` (so that
//                             ε = 0, an exact relation, accepts e = 0 up to rounding). Used for
//                             initial states, exit counts and R_r alike.
// - output_condition_ratio:   the smallest s with ‖C e‖ ≤ s for all e ∈ S, in the norm of the
//                             shape's output set: ellipsoid λ_max(CᵀC, D) (the 2-norm, squared);
//                             box max_k Σ_l |C_kl| w_l (the ∞-norm). The relation's output
//                             condition (CᵀC ⪯ D, or Σ_l |C_kl| w_l ≤ 1) holds iff it is ≤ 1;
//                             satisfies_output_condition applies the one acceptance rule
//                             (≤ 1 + 1e-12: rounding in the ratio; D = CᵀC exactly must pass).
// - repair_output_condition:  THE repair of a computed D that misses CᵀC ⪯ D by rounding: D
//                             scaled up by ratio·(1 + 1e-12) (the same set {eᵀDe ≤ ε²} when ε
//                             is scaled by the square root); a box's w scaled down by the ratio.
// - weighting_matrix_defect:  THE validation of an ellipsoid's D: symmetric (‖D − Dᵀ‖_F ≤
//                             1e-12 ‖D‖_F), positive definite, the output condition.
// - output_set(S, C, ε):      the set C(εS) ⊆ ŷ + O used by the ε-labels: a 2-norm ball of
//                             radius ε (ellipsoid, by CᵀC ⪯ D) or the box of radii ε Σ_l |C_kl| w_l
//                             (box: exactly C(εS)'s bounding box).
// - input_excursion(S, ε, k): max_{e ∈ εS} |k e| for a row k: ε √(k D⁻¹ kᵀ) (ellipsoid) or
//                             ε Σ_l |k_l| w_l (box), as computed (callers add their rounding
//                             allowance, e.g. the interface box of synth/pipeline/synthesis_setup.cpp).
// - bounding_half_widths(S, R, ε): the per-axis half-widths of the smallest box around R(εS)
//                             in the state frame x = R z (S in the grid frame z): ε √diag((R D Rᵀ)⁻¹)
//                             (ellipsoid) or ε |R| w (box; exact when R is a signed permutation).
//                             Where the grid relation confines x_r while it holds (R_r's cover, SPEC §12).
// Shapes are named "ellipsoid" and "box" in problem and policy files (relation_shape_name).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Dense>

namespace mlsr {

enum class RelationShape { ellipsoid, box };

const char* relation_shape_name(RelationShape shape);
// "ellipsoid" or "box"; std::nullopt for anything else.
std::optional<RelationShape> parse_relation_shape(const std::string& name);

// The unit error set S.
struct ErrorSet {
  RelationShape shape = RelationShape::ellipsoid;
  Eigen::MatrixXd D;         // ellipsoid: n×n symmetric positive definite
  Eigen::VectorXd box;       // box: n half-widths w > 0
  double rounding_norm = 0;  // ‖D‖_F (ellipsoid) or 1 / min_k w_k² (box): the allowance's factor

  static ErrorSet ellipsoid(const Eigen::MatrixXd& D);
  static ErrorSet box_set(const Eigen::VectorXd& w);
  Eigen::Index dim() const { return shape == RelationShape::ellipsoid ? D.rows() : box.size(); }
};

// The same set: same shape and the same D (ellipsoid) or w (box), bit for bit.
bool same_error_set(const ErrorSet& a, const ErrorSet& b);

// ‖e‖²_S for e of size S.dim(); no allocation. (The pointer form sums eᵀDe column by
// column, the Eigen form as e.dot(D e): each the order its callers always used.)
double gauge_squared(const ErrorSet& set, const double* e);
double gauge_squared(const ErrorSet& set, const Eigen::VectorXd& e);

// The membership rule (see above). state_scale ≥ 0: the size of the states whose
// difference e is (e.g. max |x_k|), 0 when e is exact.
bool within(const ErrorSet& set, double gauge2, double epsilon, double state_scale);

// See above. Throws Error when D is not positive definite or sizes differ.
double output_condition_ratio(const Eigen::MatrixXd& C, const ErrorSet& set);
double output_condition_ratio(const Eigen::MatrixXd& C, const Eigen::MatrixXd& D);  // the ellipsoid's
inline constexpr double output_condition_rounding = 1e-12;
inline bool satisfies_output_condition(double ratio) { return ratio <= 1.0 + output_condition_rounding; }

// See above. Returns the factor D was multiplied by (1 when CᵀC ⪯ D held: D unchanged). One
// step: a ratio computed on the scaled D may again exceed 1 by rounding (callers that need the
// condition exactly repeat until it returns 1).
double repair_output_condition(Eigen::MatrixXd& D, const Eigen::MatrixXd& C);
// The box's: w divided by the ratio when it exceeds 1. Returns max(1, ratio).
double repair_box_output_condition(Eigen::VectorXd& box, const Eigen::MatrixXd& C);

// See above: what is wrong with D as an ellipsoid's weighting matrix for the output map C
// (`none` when nothing is). D must be square with C.cols() rows and finite entries.
// One symmetry tolerance for every D: a given D is checked on entry with the same rule as
// every certificate re-checks it with, so that a D accepted on entry is never rejected by a
// certificate (computed D's are exactly symmetric; a given one is as written).
enum class WeightingDefect { none, not_symmetric, not_positive_definite, violates_output_condition };
WeightingDefect weighting_matrix_defect(const Eigen::MatrixXd& D, const Eigen::MatrixXd& C);
// "is not symmetric", "is not positive definite", "violates CᵀC ⪯ D" ("" for none): what callers
// append to the matrix's name in their messages.
const char* weighting_defect_text(WeightingDefect defect);

// The output set C(εS) ⊆ ŷ + O of the ε-labels: a ball of `radius` or a box of `radii`.
struct OutputSet {
  bool is_box = false;
  double radius = 0.0;    // ball: the 2-norm radius
  Eigen::VectorXd radii;  // box: per output (q)
};
OutputSet output_set(const ErrorSet& set, const Eigen::MatrixXd& C, double epsilon);
// A composed precision (R_r with a grid layer, SPEC §12/§15): the output set enlarged by
// a 2-norm ball of `radius` (a box is enlarged by `radius` per output: it holds the ball).
OutputSet enlarged(const OutputSet& set, double radius);
// The Minkowski sum a ⊕ b, over-approximated where the shapes differ (SPEC §15): ball ⊕ ball is
// the ball of the summed radii; a box and anything is the box of the summed per-output radii (a
// ball of radius ρ counts as ρ per output). Sound: only larger, so the ε-labels only lower values.
OutputSet minkowski_sum(const OutputSet& a, const OutputSet& b);

// max_{e ∈ εS} |row · e| (see above).
double input_excursion(const ErrorSet& set, double epsilon, const Eigen::RowVectorXd& row);

// max_{e ∈ εS} |(R e)_k| for every k (see above); R square (the model's frame).
Eigen::VectorXd bounding_half_widths(const ErrorSet& set, const Eigen::MatrixXd& frame, double epsilon);

}  // namespace mlsr
