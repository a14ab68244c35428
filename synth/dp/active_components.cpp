#include "synth/dp/active_components.hpp"

#include <algorithm>
#include <cstdint>

namespace mlsr {
namespace dp {
namespace {

// reach[a·A + b] = 1 when active state b is reachable from active state a in one step or
// more (A = the active states; transitive closure of the one-step relation).
std::vector<std::uint8_t> active_reachability(const Dfa& dfa, const std::vector<int>& active_states,
                                              const std::vector<int>& active_index) {
  const auto A = active_states.size();
  std::vector<std::uint8_t> reach(A * A, 0);
  for (size_t a = 0; a < A; ++a)
    for (int letter = 0; letter < dfa.num_letters(); ++letter) {
      const int b = active_index[static_cast<size_t>(dfa.next(active_states[a], static_cast<std::uint32_t>(letter)))];
      if (b >= 0) reach[a * A + static_cast<size_t>(b)] = 1;
    }
  for (size_t k = 0; k < A; ++k)
    for (size_t a = 0; a < A; ++a)
      if (reach[a * A + k])
        for (size_t b = 0; b < A; ++b)
          if (reach[k * A + b]) reach[a * A + b] = 1;
  return reach;
}

}  // namespace

std::vector<int> component_depths(const Dfa& dfa, const std::vector<int>& active_states, const std::vector<int>& active_index) {
  const auto A = active_states.size();
  const std::vector<std::uint8_t> reach = active_reachability(dfa, active_states, active_index);
  std::vector<int> depth(A, 0);
  for (size_t round = 0; round < A; ++round)  // longest paths in the condensation (a DAG)
    for (size_t a = 0; a < A; ++a)
      for (size_t b = 0; b < A; ++b)
        if (reach[a * A + b] && !reach[b * A + a]) depth[a] = std::max(depth[a], depth[b] + 1);
  return depth;
}

bool has_active_cycle(const Dfa& dfa, const std::vector<int>& active_states, const std::vector<int>& active_index) {
  const auto A = active_states.size();
  const std::vector<std::uint8_t> reach = active_reachability(dfa, active_states, active_index);
  for (size_t a = 0; a < A; ++a)
    if (reach[a * A + a]) return true;
  return false;
}

}  // namespace dp
}  // namespace mlsr
