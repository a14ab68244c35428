// Declared in synth/dp/dp_workspace.hpp: the successor aggregate W of a sweep and the selectors
// of a policy step's linearisation (docs/solver.md).
#include <omp.h>

#include <algorithm>

#include "common/files/best_layer.hpp"
#include "synth/dp/dp_workspace.hpp"

namespace mlsr {
namespace dp {

// W(x̂', j, q) = min over q' ∈ Q⁺_εj(q, x̂') of v(x̂', q', j), at one cell.
void successor_minimum_at(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors,
                          std::int64_t cell) {
  if (w.inside && !(*w.inside)[static_cast<size_t>(cell)]) {
    // Mass reaching a cell outside X leaves X: value 0 (the exact mode never stores it).
    std::fill(w.W.begin() + w.at(cell, 0, 0), w.W.begin() + w.at(cell + 1, 0, 0), 0.0);
    return;
  }
  for (int j = 0; j < w.L; ++j) {
    const EpsilonSuccessors& succ = successors[static_cast<size_t>(j)];
    for (int a = 0; a < w.A; ++a) {
      const auto successors_here = succ.at(cell, w.active_states[static_cast<size_t>(a)]);
      // An empty Q⁺ would make the minimum vacuous (1); count it as failure. (The undecided
      // probability takes the maximum instead.)
      double aggregate = successors_here.empty() || w.undecided ? 0.0 : 1.0;
      for (std::int32_t next : successors_here) {
        double v;
        if (dfa.accepting[static_cast<size_t>(next)]) {
          v = w.undecided ? 0.0 : 1.0;  // decided
        } else if (dfa.sink[static_cast<size_t>(next)]) {
          v = 0.0;
        } else {
          // V(x̂', q', ≤j): the best layer k ≤ j that exists at (x̂', q'), or the controller's own.
          const int b = w.active_index[static_cast<size_t>(next)];
          v = 0.0;
          if (!w.controller_layer.empty()) {
            const int k = w.controller_layer[static_cast<size_t>(w.at(cell, j, b))];
            if (k >= 0) v = w.V[static_cast<size_t>(w.at(cell, k, b))];
          } else {
            for (int k = 0; k <= j; ++k)
              if (w.present[static_cast<size_t>(w.at(cell, k, b))]) v = std::max(v, w.V[static_cast<size_t>(w.at(cell, k, b))]);
          }
        }
        aggregate = w.undecided ? std::max(aggregate, v) : std::min(aggregate, v);
      }
      w.W[static_cast<size_t>(w.at(cell, j, a))] = aggregate;
    }
  }
}

void build_successor_minimum(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors) {
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t cell = 0; cell < w.N; ++cell) successor_minimum_at(w, dfa, successors, cell);
}

// The selectors of the linear evaluation at the current V (policy steps): per W slot
// (x̂', j, q) the slot (x̂', k, q') that attains min over q' ∈ Q⁺ of max over k ≤ j in W
// (first in the order of successor_minimum_at), or a constant: −1 (0: sink, empty Q⁺,
// no layer present, outside X), −2 (1: accepting). frozen: present slots whose value is
// 0 (their clamp is active; the linear evaluation keeps them at 0).
void build_selectors(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors) {
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t cell = 0; cell < w.N; ++cell) {
    const std::int64_t base = w.at(cell, 0, 0);
    for (int k = 0; k < w.L * w.A; ++k) w.frozen[static_cast<size_t>(base + k)] = w.present[static_cast<size_t>(base + k)] && w.V[static_cast<size_t>(base + k)] <= 0.0;
    if (w.inside && !(*w.inside)[static_cast<size_t>(cell)]) {
      std::fill(w.selector.begin() + base, w.selector.begin() + w.at(cell + 1, 0, 0), std::int64_t{-1});
      continue;
    }
    for (int j = 0; j < w.L; ++j) {
      const EpsilonSuccessors& succ = successors[static_cast<size_t>(j)];
      for (int a = 0; a < w.A; ++a) {
        const auto successors_here = succ.at(cell, w.active_states[static_cast<size_t>(a)]);
        double minimum = successors_here.empty() ? 0.0 : 1.0;
        std::int64_t chosen = successors_here.empty() ? -1 : -2;
        for (std::int32_t next : successors_here) {
          double v;
          std::int64_t which;
          if (dfa.accepting[static_cast<size_t>(next)]) {
            v = 1.0;
            which = -2;
          } else if (dfa.sink[static_cast<size_t>(next)]) {
            v = 0.0;
            which = -1;
          } else {
            // The controller's layer after the step (common/files/best_layer.hpp: ties → lowest k).
            const int b = w.active_index[static_cast<size_t>(next)];
            BestLayer best;
            for (int k = 0; k <= j; ++k)
              if (w.present[static_cast<size_t>(w.at(cell, k, b))]) best.offer(k, w.V[static_cast<size_t>(w.at(cell, k, b))]);
            v = best.value;
            which = best.layer < 0 ? -1 : w.at(cell, best.layer, b);
          }
          if (v < minimum) {
            minimum = v;
            chosen = which;
          }
        }
        w.selector[static_cast<size_t>(w.at(cell, j, a))] = chosen;
      }
    }
  }
}

// W from a vector x by the selectors (a linear sweep's W; constants 1 only when affine).
void fill_selected(Workspace& w, const std::vector<double>& x) {
  const double one = w.affine ? 1.0 : 0.0;
  const auto n = static_cast<std::int64_t>(w.W.size());
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t k = 0; k < n; ++k) {
    const std::int64_t sel = w.selector[static_cast<size_t>(k)];
    w.W[static_cast<size_t>(k)] = sel >= 0 ? x[static_cast<size_t>(sel)] : (sel == -2 ? one : 0.0);
  }
}

}  // namespace dp
}  // namespace mlsr
