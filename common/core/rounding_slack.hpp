// The one floating-point error bound behind every rounding slack of the
// abstraction and the DP (SPEC §3, §6).
//
// rounding_slack(terms, factors) bounds |fl(Σ_t w̃_t·y_t) − Σ_t w_t·y_t| where
//   w_t = Π_{f < factors} m_{t,f} are products of exact 1-D Gaussian cell masses
//       m ∈ [0, 1] with Σ_t w_t ≤ 1 (a sub-stochastic row, or part of one),
//   w̃_t the stored weights: each mass computed with absolute error ≤ 4u
//       (gaussian.hpp: Φ differences on the tail side, u = 2⁻⁵³), the product
//       rounded in floating point,
//   y_t ∈ [0, 1] the (exact, already rounded) values summed against them,
// the sum formed in ANY order (partial sums, tiles, FMA or not).
//
// Derivation (standard model fl(a ∘ b) = (a ∘ b)(1 + θ), |θ| ≤ u):
//  1. one weight: |Π m̃ − Π m| ≤ Σ_f |m̃_f − m_f| · Π_{others}(1 + 4u) ≤ 4·factors·u·(1 + ε),
//     and the factors − 1 rounded products add ≤ (factors − 1)·u·|Π m̃| ≤ factors·u·(1 + ε):
//     |w̃_t − w_t| ≤ 5·factors·u·(1 + ε);
//  2. Σ_t |w̃_t − w_t|·y_t ≤ terms·5·factors·u·(1 + ε)  (y ≤ 1);
//  3. the products w̃_t·y_t are rounded once each: ≤ u·Σ w̃_t ≤ u·(1 + ε);
//  4. any summation order of `terms` non-negative numbers errs by ≤ (terms − 1)·u·Σ|x|
//     (Higham, Accuracy and Stability, §4.2) ≤ terms·u·(1 + ε);
// where ε = terms·5·factors·u collects the second-order terms (≤ 1e-3 for
// terms·factors ≤ 10¹¹). Total ≤ (terms·(5·factors + 1) + 1)·u·(1 + ε); with
// u·(1 + ε) ≤ 1.2e-16 and one extra term of margin:
//     rounding_slack(terms, factors) = (terms·(5·factors + 1) + 2)·1.2e-16.
// The DP subtracts the slack of each expectation, so the computed operator lies
// below the exact one (docs/solver.md). Chained 1-D contractions (separable and
// snapped modes) carry the error of earlier stages through weights summing to
// ≤ 1 + 4u·w, so their bound is the sum of the per-stage bounds
// (contraction_rounding_slack). A reported truncation bound (in_box − kept and
// the dropped small entries) is a sum of computed masses: rounding_slack of
// those masses, added so that the reported bound stays an upper bound.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

namespace mlsr {

// The unit roundoff u = 2⁻⁵³ of the standard model fl(a ∘ b) = (a ∘ b)(1 + θ), |θ| ≤ u: the
// factor of the elementwise and summation bounds of the relation re-checks (γ_k = k·u terms).
inline constexpr double unit_roundoff = std::numeric_limits<double>::epsilon() / 2;

// u·(1 + ε) rounded up (u = 2⁻⁵³ ≈ 1.11e-16).
inline constexpr double rounding_unit_bound = 1.2e-16;

inline double rounding_slack(std::int64_t terms, int factors) {
  return (static_cast<double>(terms) * (5.0 * factors + 1.0) + 2.0) * rounding_unit_bound;
}

// Expectation by a chain of 1-D contractions with terms_per_stage[d] weights each.
inline double contraction_rounding_slack(const std::vector<std::int64_t>& terms_per_stage) {
  double slack = 0.0;
  for (std::int64_t w : terms_per_stage) slack += rounding_slack(w, 1);
  return slack;
}

// The same chain whose stage s sums terms_per_stage[s] weights, each a product of
// factors_per_stage[s] 1-D masses (the block mode: one stage per block of coordinates).
inline double contraction_rounding_slack(const std::vector<std::int64_t>& terms_per_stage,
                                         const std::vector<int>& factors_per_stage) {
  double slack = 0.0;
  for (size_t s = 0; s < terms_per_stage.size(); ++s) slack += rounding_slack(terms_per_stage[s], factors_per_stage[s]);
  return slack;
}

// The strictly positive floor added to every row's cost δ_ij + slack. It makes
// the cost c_min > 0 on every row, which makes the fixed point of the DP
// operator (optimal or of a fixed policy) unique (docs/solver.md, uniqueness
// lemma) — the basis for certifying any iterate V with V ≤ T^μ(V). Far below
// any tolerance (10⁻¹⁴ per step costs ≤ 10⁻¹⁰ over 10⁴ steps).
inline constexpr double cost_floor = 1e-14;

}  // namespace mlsr
