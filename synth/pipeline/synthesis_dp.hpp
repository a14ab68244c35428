// The robust DP on a synthesis's own abstraction, whichever mode it built: the synthesis seen as
// the DP's model (synth/dp/dp_model.hpp), so that dp/ never includes the pipeline.
#pragma once

#include "synth/dp/dp_model.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// s's abstraction, DFA, ε-successors and δ (s.delta, computed or overridden); a view of s.
DpModel dp_model_of(const Synthesis& s);

// The robust DP (SPEC §6) on the abstraction of s's method with s's DFA, ε-successors and δ,
// for `layers` (s.layers, or a slab's cut of them in a distributed run).
RobustDpResult solve_robust_dp(const Synthesis& s, const LayerStructure& layers, const RobustDpSettings& settings);

}  // namespace mlsr
