// The DP's slots (SPEC §6): one per (cell x̂, layer i, active DFA state q), stored cell-major —
// per cell L × A values contiguous (A = the active DFA states: neither accepting nor a sink), as
// the kernels read them — and their place in the result layout L × Q × cells
// (RobustDpResult::index). A slot is present when layer i exists at (x̂, q)
// (LayerStructure::present). The DP (robust_dp.hpp) and the progress policy
// (progress_policy.hpp) share this one layout.
#pragma once

#include <cstdint>
#include <vector>

#include "common/logic/dfa.hpp"
#include "synth/dp/layer_structure.hpp"

namespace mlsr {

struct SlotLayout {
  int L = 0, A = 0, Q = 0, M = 0;  // layers, active DFA states, DFA states, inputs
  std::int64_t N = 0;              // cells
  std::vector<int> active_states;  // a → q
  std::vector<int> active_index;   // q → a or -1
  std::vector<std::uint8_t> present;  // N × L × A

  int K() const { return L * A; }  // slots per cell
  std::int64_t at(std::int64_t cell, int layer, int a) const { return (cell * L + layer) * A + a; }
  // The result layout's index of (layer, DFA state q, cell), and of the slot (cell, layer, a).
  std::int64_t out(int layer, int q, std::int64_t cell) const {
    return (static_cast<std::int64_t>(layer) * Q + q) * N + cell;
  }
  std::int64_t out_of(std::int64_t cell, int layer, int a) const {
    return out(layer, active_states[static_cast<size_t>(a)], cell);
  }
};

// The active DFA states in ascending order (a → q) and their indices (q → a, or −1).
void index_active_states(const Dfa& dfa, std::vector<int>& active_states, std::vector<int>& active_index);

// The layout of `cells` cells and `inputs` inputs, its present slots marked from the layers.
SlotLayout make_slot_layout(const Dfa& dfa, const LayerStructure& layers, std::int64_t cells, int inputs);

// The controller's layer after a step, per slot (x̂', j, b) of the layout: the layer k ≤ j it
// takes at (x̂', q_b) when switching to j — the best present k by `values` (result layout
// L × Q × cells), the one rule of common/files/best_layer.hpp — or −1 when none exists.
std::vector<std::int8_t> controller_layers(const SlotLayout& s, const std::vector<double>& values);

}  // namespace mlsr
