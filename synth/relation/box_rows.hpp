// The one row check of a box's invariance (SPEC §15), shared by the grid's box pairs
// (check_box_pair) and the reduced-order box R_r (check_reduced_box).
//
// A box {|e_k| ≤ v_k} maps into the box of targets T under e⁺ = M e + d, |d_k| ≤ c_k, iff for
// every row k:  Σ_l |M_kl| v_l + c_k ≤ T_k.  M is the computed fl(M) of a sum of products with
// `inner_terms` products per entry (M = A + B K + Bw F: m + p), so its exact entries obey
// |M_exact| ≤ |fl(M)| + γ·magnitude elementwise, γ = 2(inner_terms + 3)u, magnitude the
// same sum of absolute values (|A| + |B||K| + |Bw||F|). box_row_sums returns, per row k,
//   lhs_k = (scale · Σ_l (|fl(M)| + γ·magnitude)_kl v_l + c_k) · box_sum_rounding(n),
// an upper bound on the exact left side times `scale` (the sums rounded up, u = 2⁻⁵³,
// common/core/rounding_slack.hpp). The caller compares lhs_k with its T_k.
#pragma once

#include <Eigen/Dense>

namespace mlsr {

// 1 + 2(n + 4)u: the rounding of a sum of n + 1 non-negative terms, with margin.
double box_sum_rounding(Eigen::Index n);

Eigen::VectorXd box_row_sums(const Eigen::MatrixXd& M, const Eigen::MatrixXd& magnitude, Eigen::Index inner_terms,
                             double scale, const Eigen::VectorXd& widths, const Eigen::VectorXd& offset);

}  // namespace mlsr
