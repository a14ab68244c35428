// The tuned problem (SPEC §13, docs/tuning.md): the TOML text `mlsr tune` writes, which
// `mlsr synth` turns into the layer search's winner without searching again.
//
// Input: the problem as read (its source_text is parsed again, so that every key the search
// does not decide keeps the user's spelling) and the search's result.
// Output: that TOML with [layers_auto] replaced by the winner's [[layers]] (ε, covers), the
// relation every candidate used (similarity.D for an ellipsoid, a computed box's
// similarity.box), abstraction.method, synthesis.max_iterations when the final DP was capped,
// the optimised ellipsoid's fixed gain as interface.feedback = "given" with K, and
// reduction.cover_epsilon, under a comment naming the source and the search.
// Guarantee: load → synthesize of the text reproduces result.synthesis (same bound, same
// policy file but for timings). input.source_text must be the text `input` was read from.
#pragma once

#include <string>

#include "common/spec/problem.hpp"
#include "synth/search/layer_search_result.hpp"

namespace mlsr {

std::string tuned_problem_text(const Problem& input, const LayerSearchResult& result);

}  // namespace mlsr
