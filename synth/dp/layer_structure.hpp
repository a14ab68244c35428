// Where each layer exists and which switches are allowed (SPEC §6).
//
// Layer i exists at (x̂, q) iff x̂ is inside X, x̂'s centre (state frame) lies
// in the layer's cover, q is active (neither accepting nor a sink) and, with
// dfa_states = "self-loop", q has a self-loop. Switching is either optimised
// over all target layers j, or fixed: for each (i, x̂) where layer i exists,
// the first rule with from = i whose region contains x̂'s centre gives j.
// Indices are 0-based.
#pragma once

#include <cstdint>
#include <vector>

#include "common/logic/dfa.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"

namespace mlsr {

struct LayerStructure {
  int num_layers = 0;
  std::vector<std::vector<std::uint8_t>> cell_present;   // [layer][cell]
  std::vector<std::vector<std::uint8_t>> state_present;  // [layer][DFA state]
  SwitchingMode switching = SwitchingMode::optimal;
  std::vector<std::vector<std::int8_t>> fixed_next;  // [layer][cell]: target layer or -1 (fixed mode)

  bool present(int layer, std::int64_t cell, int q) const {
    return cell_present[static_cast<size_t>(layer)][static_cast<size_t>(cell)] &&
           state_present[static_cast<size_t>(layer)][static_cast<size_t>(q)];
  }
};

// The layers j a slot of layer i at `cell` may switch to, first ≤ j < end: all layers
// (optimised switching) or the one its fixed rule gives (fixed switching). The one
// statement of the switching range: the DP's kernels and the progress policy ask it.
struct SwitchTargets {
  int first = 0, end = 0;
};
inline SwitchTargets switch_targets(const LayerStructure& layers, int layer, std::int64_t cell) {
  if (layers.switching == SwitchingMode::fixed) {
    const int j = layers.fixed_next[static_cast<size_t>(layer)][static_cast<size_t>(cell)];
    return {j, j + 1};
  }
  return {0, layers.num_layers};
}

// Throws Error (bad input) for an empty cover, and in fixed mode for a
// (layer, cell) where the layer exists but no rule applies.
LayerStructure make_layer_structure(const Problem& problem, const LinearModel& model, const Grid& grid,
                                    const Dfa& dfa);

}  // namespace mlsr
