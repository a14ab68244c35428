// Declared in synth/dp/dp_workspace.hpp.
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "synth/dp/dp_workspace.hpp"

namespace mlsr {
namespace dp {

void share_used_inputs(Workspace& w) {
  if (!w.communication) return;
  std::vector<double> used(w.input_used.begin(), w.input_used.end());
  global_max(w, used.data(), w.M);
  for (int u = 0; u < w.M; ++u) w.input_used[static_cast<size_t>(u)] = used[static_cast<size_t>(u)] > 0.0 ? 1 : 0;
}

SweepChange swap_values_and_measure_change(Workspace& w) {
  double change = 0.0;
  int decreased = 0, increased = 0;
  std::swap(w.difference, w.previous_difference);
#pragma omp parallel for reduction(max : change) reduction(| : decreased, increased) schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (size_t k = 0; k < w.V.size(); ++k) {
    const double d = w.V_next[k] - w.V[k];
    w.difference[k] = d;
    change = std::max(change, std::abs(d));
    decreased |= d < 0.0 ? 1 : 0;
    increased |= d > 0.0 ? 1 : 0;
  }
  std::swap(w.V, w.V_next);
  double reduced[3] = {change, static_cast<double>(decreased), static_cast<double>(increased)};
  global_max(w, reduced, 3);
  return {reduced[0], reduced[1] == 0.0, reduced[2] == 0.0};
}

}  // namespace dp
}  // namespace mlsr
