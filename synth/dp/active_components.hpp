// The components of the active DFA states (neither accepting nor a sink), for the solver's
// decisions that depend on the specification's shape (docs/solver.md): whether a policy step
// can help at all (an active cycle), and the depth of each state's component, which sizes the
// interval check's margin. Input: the DFA and its active states (slot_layout.hpp's
// index_active_states). Internal to synth/dp/.
#pragma once

#include <vector>

#include "common/logic/dfa.hpp"

namespace mlsr {
namespace dp {

// For the upper candidate: per active state a (index into active_states), the length of
// the longest chain of strongly connected components of active DFA states that starts at
// a's component (0 when every active successor of a is in a's own component). A value at
// q depends on q's own component and on components of smaller depth only, so a margin
// τ·(1 + depth) decreases along every transition out of a component (docs/solver.md).
std::vector<int> component_depths(const Dfa& dfa, const std::vector<int>& active_states, const std::vector<int>& active_index);

// Whether some active DFA state can return to itself (one step or more). Without such a
// cycle the values are exact after one sweep per state of the longest chain, and a
// policy step would only cost sweeps.
bool has_active_cycle(const Dfa& dfa, const std::vector<int>& active_states, const std::vector<int>& active_index);

}  // namespace dp
}  // namespace mlsr
