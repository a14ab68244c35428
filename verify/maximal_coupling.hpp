// The maximal coupling of N(0, I) and N(γ, I) (SPEC §8, paper appendix): the kernel
// W_ij of the refined controller, with γ = F_ij x_Δ.
//
// Input: the real noise w ~ N(0, I_p) (already drawn), the shift γ ∈ ℝ^p and an engine.
// Output: ŵ_γ with ŵ_γ ~ N(γ, I_p) whenever w ~ N(0, I_p), and
//   P(ŵ_γ = w) = 1 − TV(N(0, I), N(γ, I)) = 2 Φ(−‖γ‖ / 2),
// the largest value any coupling attains. Algorithm: keep ŵ_γ = w with probability
// min(1, exp(γᵀw − ‖γ‖²/2)); otherwise draw ŵ_γ from the residual density
// ∝ (φ(· − γ) − φ(·))⁺ by rejection sampling (propose v ~ N(γ, I), accept with
// probability 1 − min(1, φ(v)/φ(v − γ))). The acceptance depends on v only through
// γᵀv, so the proposal is drawn along γ/‖γ‖ (one normal per trial) and the orthogonal
// part once, which is the same distribution. The caller forms ŵ = ŵ_γ − γ ~ N(0, I).
// The expected number of normals drawn per call is ≤ 1 + p (the residual branch has
// probability TV and takes 1/TV trials on average). Allocation-free.
#pragma once

#include <span>

#include "verify/random_stream.hpp"

namespace mlsr {

// Fills `out` with independent N(0, 1) draws (Boost.Random ziggurat).
void draw_standard_normal(std::span<double> out, RandomEngine& rng);

// One uniform draw in [0, 1).
double draw_uniform01(RandomEngine& rng);

// Writes ŵ_γ into w_gamma (size p = w.size() = gamma.size(); may not alias w).
// Returns true iff the coupling holds (ŵ_γ = w exactly).
bool draw_maximal_coupling(std::span<const double> w, std::span<const double> gamma,
                           std::span<double> w_gamma, RandomEngine& rng);

// P(ŵ_γ = w) = 2 Φ(−‖γ‖/2) for a shift of norm ‖γ‖.
double coupling_probability(double gamma_norm);

}  // namespace mlsr
