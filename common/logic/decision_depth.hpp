// The most steps a run of the DFA can stay undecided (SPEC §4, §8).
//
// Input: a DFA (common/logic/dfa.hpp). Output: d, the number of states on the longest path of
// active states (neither accepting nor sink), when the active states hold no cycle; std::nullopt
// when they hold one (a run can stay undecided for ever, e.g. F or U formulas).
// Guarantee: every run that is at an active state reads at most d letters before it is at an
// accepting or a sink state, whatever the letters. Why it matters: the product's runs move
// along the DFA's transitions only, so after d steps no run is undecided, and the bound within
// a horizon H ≥ d is the bound itself (synth/dp/horizon_bound.hpp).
#pragma once

#include <optional>

#include "common/logic/dfa.hpp"

namespace mlsr {

std::optional<int> decision_depth(const Dfa& dfa);

}  // namespace mlsr
