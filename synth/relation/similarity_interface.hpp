// The feedback interface u = û + K_ij (x − x̂) in the quantification (SPEC §15).
//
// Input: a SimilarityInput with feedback ≠ none, its B (grid frame), margin (per input axis)
// and, for "given", K (m×n, grid frame). Output: the layers' similarity with K[i][j].
// - given: every pair is quantified on the closed loop A + B K (either shape; a computed D
//   or box is then that of the closed loop), and a layer i whose excursion
//   max_{e ∈ ε_i S} |(K e)_a| (the relation's input_excursion) exceeds margin_a on some axis
//   gets δ_ij = 1 for every j, with a warning: the applied input could leave U there.
// - optimised, box: K_ij is a variable of each box pair (similarity_box.hpp).
// - optimised, ellipsoid: one K and D from the smallest invariant ellipsoid of layer 1's
//   self-pair without coupling, e⁺ = (A + B K) e − β, with max |K e| ≤ margin on it — convex in
//   X = ε² D⁻¹, Y = K X (invariant_ellipsoid.hpp, the quantifier R_r uses) — then every pair
//   as with that K given (so check_pair certifies each). A given [similarity] D is refused.
// Guarantees: as quantify_layers, plus the excursion of every reported K_ij on ε_i S is
// ≤ margin (checked with the rounding of its sum bounded).
#pragma once

#include "synth/relation/similarity.hpp"

namespace mlsr {

LayerSimilarity quantify_with_interface(const SimilarityInput& input);

}  // namespace mlsr
