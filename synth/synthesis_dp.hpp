// The robust DP on a synthesis's own abstraction, whichever mode it built (one visit of
// Synthesis::abstraction; synth/robust_dp.hpp has one overload per mode).
#pragma once

#include "synth/layer_structure.hpp"
#include "synth/robust_dp.hpp"
#include "synth/synthesis_state.hpp"

namespace mlsr {

// The robust DP (SPEC §6) on the abstraction of s's method with s's DFA, ε-successors and δ,
// for `layers` (s.layers, or a slab's cut of them in a distributed run).
RobustDpResult solve_robust_dp(const Synthesis& s, const LayerStructure& layers, const RobustDpSettings& settings);

}  // namespace mlsr
