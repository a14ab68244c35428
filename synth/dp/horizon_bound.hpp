// The stored policy's bound within the verifier's horizon (SPEC §6, §8; docs/solver.md,
// "The bound within the horizon").
//
// The DP's bound V (certified: V ≤ T̃^μ V) is a lower bound on the probability that the
// refined controller of the stored policy μ eventually satisfies φ. A run that needs more
// steps than the verifier simulates is undecided there and counts as a failure, so V alone
// cannot be checked by a finite simulation: where waiting costs nothing (δ = 0), a policy
// may reach its value only after 10⁵ steps. This is the number that can be checked:
//
//   V_H(s) ≥ V(s) − u_H(s),   u_k = G^k(1),
//   G(u)(s) = Σ_x̂' P(x̂'|x̂, û_s) · max_{q' ∈ Q⁺_εj(q, C x̂')} u(x̂', q', κ)   (0 where decided),
//
// V_H the robust value of μ within H steps (what runs of H steps can count), u_k the worst-case
// probability that a run is still undecided after k steps, with the controller's own layer κ
// after each step (the best k ≤ j by the stored V, FixedPolicy::controller_values). Why:
// T^μ U − T^μ W ≤ G(U − W) for U ≥ W (clip and cost cancel, a minimum over q' moves by at most
// the largest difference), so V_∞ − V_H = (T^μ)^H V_∞ − (T^μ)^H 0 ≤ G^H(1) = u_H, and V ≤ V_∞.
// G is monotone and positively homogeneous, so a decay seen over the last m sweeps certifies
// itself: ũ_k ≤ β ũ_{k−m} gives u_H ≤ β^⌊(H−k)/m⌋ ũ_k (synth/dp/undecided_tail.cpp; m = k is the
// rule u_H ≤ ũ_k · ρ^(⌊H/k⌋−1), ρ = max ũ_k, m = 1 the settled rate of a slow but steady policy).
// The iteration stops once f·ρ ≤ margin (then V_H ≥ V − margin everywhere: a policy that
// decides fast costs a few dozen sweeps), or once that bound has stalled, after at most
// max(64, H/4) sweeps. Each expectation is rounded up by its slack (the interval check's upper
// operator), so the computed ũ is above the exact one. Where the tail neither reached the margin
// nor certified a decay (f > 1/2), the value within H itself is computed too —
// V_k = (T̃^μ_κ)^k 0, Jacobi sweeps of the stored policy from 0, the DP's operator (rounded down)
// with the controller's layer κ, k ≤ H, stopping early once V_k ≥ V − margin everywhere or at a
// fixed point (every iterate from 0 is a bound within k ≤ H steps) — and the larger is kept. The stored
// values are min(V, max(V − f · ũ_k, V_H)) (f = 1 when exact): never above V.
// A formula whose DFA decides every run within d ≤ H steps (common/logic/decision_depth.hpp: no
// cycle among the active states, e.g. G[0,N] or X[N]) needs no sweep: u_d = 0 whatever the
// policy, the stored values are V (sweeps = 0, exact).
// Runs distributed (settings.communication) as the DP does.
#pragma once

#include <cstdint>
#include <vector>

#include "synth/dp/dp_model.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/robust_dp.hpp"

namespace mlsr {

struct HorizonBound {
  std::int64_t horizon = 0;    // H (0: not computed)
  std::int64_t sweeps = 0;     // k (0: the DFA decides every run within H steps)
  bool exact = false;          // u: k = H or a fixed point of G (u_H = u_k); else its tail
  bool direct = false;         // V_H computed too (the tail did not reach the margin); sweeps counts both
  double largest_undecided = 0.0;  // ρ = max u_k
  double tail_factor = 1.0;        // f: u_H ≤ f · u_k (1 when exact; undecided_tail.cpp)
  std::vector<double> value;   // the bound within H, result layout L × Q × cells (1 at accepting states)
  double block_multiply_adds = 0.0;  // the block mode: the multiply-adds of these sweeps (this rank's; summed by the distributed DP)
  double seconds = 0.0;
};

// For the policy and values of `dp` (the synthesis's DP, or a slab's result with the slab's
// `layers`) on the model m. dp_settings: the DP's (its thread and distribution settings are kept).
// margin ≤ 0: no early stop.
HorizonBound horizon_bound(const DpModel& m, const LayerStructure& layers, const RobustDpResult& dp,
                           const RobustDpSettings& dp_settings, std::int64_t horizon, double margin);

}  // namespace mlsr
