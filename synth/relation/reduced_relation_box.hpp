// The reduced-order relation R_r with a box error set (SPEC §12 with §15):
// R_r = {(x_r, x) : |e_k| ≤ ε_r w_k}, e = x − P x_r − c, e⁺ = (A + B K_r) e + d, d in the
// disturbance zonotope of reduced_relation.hpp (centre + generators · [−1, 1]^g, the truncated
// Gaussian box G included).
//
// Quantification: one LP (CSDP with 1×1 blocks). The exact worst case of |(M e + d)_k| over
// the box |e| ≤ W and the zonotope is Σ_l |M_kl| W_l + h_k with h_k = |centre_k| + Σ_g |G_kg|
// (every generator, none dropped). With W the box and V = K diag(W) (the box's analogue of
// X = D⁻¹, Y = K X) M diag(W) = A diag(W) + B V is linear, so
//   minimise t  s.t.  Σ_l T_kl + h_k ≤ W_k,  T_kl ≥ |A_kl W_l + (B V)_kl|,
//                     Σ_l |C_ql| W_l ≤ t (every output q),  Σ_l |V_al| ≤ k_a (the interface's
//                     share of U per input), W ≥ 10⁻⁴ max h  (objective t + 10⁻⁶ Σ_l W_l)
// is convex and exact: its optimum is the smallest output radius t of any invariant box with
// any gain. K_r = V diag(W)⁻¹, ε_r = t and w = W / t (so max_q Σ_l |C_ql| w_l = 1, the box's
// output condition). Solved in units of max_k h_k, with back-offs 1e-9 … 1e-3.
// Guarantee: the result passed check_reduced_box, which never uses the solver: it recomputes
// the zonotope from the model and boxes, bounds |A + B K_r| and every sum with its rounding,
// checks Σ_l |M_kl| ε_r w_l + h_k ≤ ε_r w_k per row, and maps the box's vertices (up to 12
// dimensions) and seeded random points of the box, with the zonotope's per-row extreme points
// and random vertices, by the error dynamics: every image must lie in the box.
#pragma once

#include "synth/relation/reduced_relation.hpp"

namespace mlsr {

ReducedRelation quantify_reduced_box(const ReducedModel& model, const Box& reduced_box, const Box& input_box,
                                     double truncation_budget, const ReducedRelationOptions& options);

// The check of a box R_r (check_reduced_relation dispatches here for shape = box).
ReducedRelationCheck check_reduced_box(const ReducedModel& model, const ReducedRelation& relation,
                                       int samples = 256);

}  // namespace mlsr
