// Box-shaped grid relations (SPEC §15): R_i = {(x̂, x) : |x_k − x̂_k| ≤ ε_i w_k}, one w shared
// by all layers (so R_1 ⊇ R_2 ⊇ …), interface u = û.
//
// Inputs: the grid-frame system of SimilarityInput (A, Bw, C, deviation widths g: β ∈
// box[−g/2, g/2]), the layers ε_1 > … > 0 and a box w > 0 (given, or box_widths below).
// Pair (i, j): find F_ij minimising r subject to, with M = A + Bw F,
//   Σ_l |M_kl| ε_i w_l + g_k/2 ≤ ε_j w_k   for every row k                      (invariance)
//   ‖F e‖₂ ≤ r for every vertex e of ε_i·box(w)                                    (input bound)
// (the first is the exact worst case of |(M e − β)_k| over e ∈ ε_i S and β ∈ B). It is an
// SDP with 1×1 blocks (|M_kl| ≤ T_kl) and one (p+1)-block per vertex pair ±e (up to
// max_box_vertex_dim state dimensions; above it the bound Σ_l ε_i w_l ‖F_{:,l}‖₂ ≤ r, one
// block per column). δ_ij = 1 − 2Φ(−r/2) (delta_from_r).
// Guarantees: every reported (F, r) passed check_box_pair, an exact re-check in Eigen that
// never uses the solver: the invariance rows with the rounding of their sums bounded, and r
// recomputed from F as the largest ‖F e‖ over all vertices (or the column bound), backed off.
// F = 0 is tried first (δ = 0 when A alone keeps the box). No such point: infeasible,
// δ = 1, r = +∞ and a warning (as for the ellipsoid).
#pragma once

#include <string>

#include <Eigen/Dense>

#include "synth/relation/similarity.hpp"

namespace mlsr {

inline constexpr int max_box_vertex_dim = 12;

// The documented default box (docs/similarity.md): the smallest invariant box of layer 1's
// self-pair with F = 0, w∞ = (I − |A|)⁻¹ g/2 where ρ(|A|) < 1 (then e⁺ = A e − β keeps
// |e| ≤ w∞), otherwise w∞ = g/2 (the deviation box's own shape); then normalised so that
// max_k Σ_l |C_kl| w_l = 1 (‖C e‖_∞ ≤ ε on ε S). A given input.box is returned as is.
// Throws mlsr::Error when no positive box results (e.g. a zero cell width).
Eigen::VectorXd box_widths(const SimilarityInput& input);

struct BoxPairCheck {
  bool passed = false;
  double worst_row_ratio = 0.0;  // max_k (Σ_l |M_kl| ε_i w_l + g_k/2) / (ε_j w_k), rounding bounded
  double input_bound = 0.0;      // max over the vertices of ‖F e‖ (or the column bound)
  std::string reason;            // empty when passed
};

// The independent re-check of a box pair at radius r (see above).
// With an interface gain K (m×n, non-empty): M = A + B K + Bw F and, in addition, the input
// excursion ε_i Σ_l |K_al| w_l ≤ margin_a (system.B, system.margin).
BoxPairCheck check_box_pair(const SimilarityInput& system, const Eigen::VectorXd& w, double epsilon_from,
                            double epsilon_to, const Eigen::MatrixXd& F, double r,
                            const Eigen::MatrixXd& K = Eigen::MatrixXd());

// One pair (λ is 0: a box needs no S-procedure multiplier). With system.feedback = optimised
// K_ij is a variable of the same SDP (M = A + B K + Bw F, |K̃_al| ≤ u_al, Σ_l u_al ≤ margin_a).
PairSimilarity quantify_box_pair(const SimilarityInput& system, const Eigen::VectorXd& w, double epsilon_from,
                                 double epsilon_to);

// All pairs with w = box_widths(input); result.set = the box with half-widths w.
LayerSimilarity quantify_box_layers(const SimilarityInput& input);

}  // namespace mlsr
