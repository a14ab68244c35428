#include "synth/dp/slot_layout.hpp"

#include "common/files/best_layer.hpp"

namespace mlsr {

void index_active_states(const Dfa& dfa, std::vector<int>& active_states, std::vector<int>& active_index) {
  active_states.clear();
  active_index.assign(static_cast<size_t>(dfa.num_states), -1);
  for (int q = 0; q < dfa.num_states; ++q)
    if (dfa.is_active(q)) {
      active_index[static_cast<size_t>(q)] = static_cast<int>(active_states.size());
      active_states.push_back(q);
    }
}

SlotLayout make_slot_layout(const Dfa& dfa, const LayerStructure& layers, std::int64_t cells, int inputs) {
  SlotLayout s;
  s.L = layers.num_layers;
  s.Q = dfa.num_states;
  s.N = cells;
  s.M = inputs;
  index_active_states(dfa, s.active_states, s.active_index);
  s.A = static_cast<int>(s.active_states.size());
  s.present.assign(static_cast<size_t>(s.N * s.K()), 0);
  for (std::int64_t cell = 0; cell < s.N; ++cell)
    for (int i = 0; i < s.L; ++i)
      for (int a = 0; a < s.A; ++a)
        s.present[static_cast<size_t>(s.at(cell, i, a))] =
            layers.present(i, cell, s.active_states[static_cast<size_t>(a)]) ? 1 : 0;
  return s;
}

std::vector<std::int8_t> controller_layers(const SlotLayout& s, const std::vector<double>& values) {
  std::vector<std::int8_t> layer(static_cast<size_t>(s.N * s.K()), -1);
  for (std::int64_t cell = 0; cell < s.N; ++cell)
    for (int j = 0; j < s.L; ++j)
      for (int b = 0; b < s.A; ++b) {
        BestLayer best;
        for (int k = 0; k <= j; ++k)
          if (s.present[static_cast<size_t>(s.at(cell, k, b))]) best.offer(k, values[static_cast<size_t>(s.out_of(cell, k, b))]);
        layer[static_cast<size_t>(s.at(cell, j, b))] = static_cast<std::int8_t>(best.layer);
      }
  return layer;
}

}  // namespace mlsr
