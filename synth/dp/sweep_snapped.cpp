// Declared in synth/dp/dp_workspace.hpp: the snapped kernel (common/abstraction/snapped_abstraction.hpp).
#include <omp.h>

#include <algorithm>
#include <vector>

#include "synth/dp/bellman_rule.hpp"
#include "synth/dp/dp_workspace.hpp"

namespace mlsr {
namespace dp {
namespace {

// The multiply-adds of one convolve() with K vectors, from the loops it runs: stage d, for
// each of its outer lines and extended targets e, one weight per source x in
// [t − h, t + h] ∩ [0, length) times the inner lanes (K × the extended sizes after d).
double convolve_multiply_adds(const SnappedAbstraction& fast, int K) {
  double total = 0.0;
  std::int64_t inner = K;
  for (int d = fast.state_dim - 1; d >= 0; --d) {
    std::int64_t outer = 1;
    for (int e = 0; e < d; ++e) outer *= fast.cells[static_cast<size_t>(e)];
    const int length = fast.cells[static_cast<size_t>(d)], extended = fast.extended_cells[static_cast<size_t>(d)];
    const int h = fast.halo[static_cast<size_t>(d)], start = fast.extended_first[static_cast<size_t>(d)];
    std::int64_t weights = 0;
    for (int e = 0; e < extended; ++e) {
      const int t = start + e;
      weights += std::max(0, std::min(length - 1, t + h) - std::max(0, t - h) + 1);
    }
    total += static_cast<double>(weights) * static_cast<double>(outer) * static_cast<double>(inner);
    inner *= extended;
  }
  return total;
}

}  // namespace

// The sweep on the snapped abstraction: one convolution of W per sweep, then each input's
// expectation at a cell is a row of the result (a lookup by the cell's target). Inputs are
// visited in ascending order, so the choices (and ties) are those of the exact sweep.
SweepChange sweep_snapped(Workspace& w, const SnappedAbstraction& fast, FastBuffers& buffers,
                          const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate) {
  const int LA = w.L * w.A;
  // One convolution, then cell by cell (one parallel loop): each input's
  // expectations are a row of G.
  fast.convolve(w.read(), LA, buffers.expectation.data(), buffers.scratch.data(), w.threads);
  w.multiply_adds += convolve_multiply_adds(fast, LA);
  const double* G = buffers.expectation.data();
  std::vector<double> cost(static_cast<size_t>(w.L * w.L));  // δ_ij + s + floor
  for (int i = 0; i < w.L; ++i)
    for (int j = 0; j < w.L; ++j) cost[static_cast<size_t>(i * w.L + j)] = delta(i, j) + row_cost(w, fast.slack);
#pragma omp parallel num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  {
    std::vector<double> best(static_cast<size_t>(LA)), zeros(static_cast<size_t>(LA), 0.0);
    std::vector<std::int32_t> best_input(static_cast<size_t>(LA)), best_layer(static_cast<size_t>(LA));
#pragma omp for schedule(dynamic, 256)
    for (std::int64_t cell = 0; cell < w.N; ++cell) {
      if (!w.cell_any[static_cast<size_t>(cell)]) continue;
      const std::int32_t* targets = fast.target.data() + cell * w.M;
      const std::int64_t base = w.at(cell, 0, 0);
      if (evaluate) {
        // Only the stored choice of each slot: L·A lookups instead of M·L·A.
        for (int k = 0; k < LA; ++k) {
          const auto slot = static_cast<size_t>(base + k);
          if (!w.present[slot]) continue;
          const std::int32_t t = targets[w.choice_input[slot]];
          const int j = w.choice_layer[slot];
          const double e = t < 0 ? 0.0 : G[static_cast<std::int64_t>(t) * LA + j * w.A + k % w.A];
          w.V_next[slot] = evaluated_value(w, slot, e, cost[static_cast<size_t>((k / w.A) * w.L + j)]);
        }
        continue;
      }
      // The rule of fold_candidates (candidate_wins, input-then-layer order), with the
      // slot's state kept in locals across the inputs.
      for (int k = 0; k < LA; ++k) {
        const auto slot = static_cast<size_t>(base + k);
        best[static_cast<size_t>(k)] = -1.0;
        best_input[static_cast<size_t>(k)] = w.choice_input[slot];
        best_layer[static_cast<size_t>(k)] = w.choice_layer[slot];
      }
      for (int u = 0; u < w.M; ++u) {
        const std::int32_t t = targets[u];
        const double* acc = t < 0 ? zeros.data() : G + static_cast<std::int64_t>(t) * LA;
        for (int i = 0; i < w.L; ++i) {
          const SwitchTargets switching = switch_targets(layers, i, cell);
          for (int a = 0; a < w.A; ++a) {
            const int k = i * w.A + a;
            if (!w.present[static_cast<size_t>(base + k)]) continue;
            const std::int32_t incumbent_input = w.choice_input[static_cast<size_t>(base + k)];
            const std::int32_t incumbent_layer = w.choice_layer[static_cast<size_t>(base + k)];
            double b = best[static_cast<size_t>(k)];
            for (int j = switching.first; j < switching.end; ++j) {
              const double c = candidate_value(acc[j * w.A + a], cost[static_cast<size_t>(i * w.L + j)]);
              if (candidate_wins(c, b, u == incumbent_input && j == incumbent_layer)) {
                b = c;
                best_input[static_cast<size_t>(k)] = u;
                best_layer[static_cast<size_t>(k)] = j;
              }
            }
            best[static_cast<size_t>(k)] = b;
          }
        }
      }
      for (int k = 0; k < LA; ++k) {
        const auto slot = static_cast<size_t>(base + k);
        if (!w.present[slot]) continue;
        w.V_next[slot] = best[static_cast<size_t>(k)];
        w.choice_input[slot] = best_input[static_cast<size_t>(k)];
        w.choice_layer[slot] = best_layer[static_cast<size_t>(k)];
      }
    }
  }
  return swap_values_and_measure_change(w);
}

}  // namespace dp
}  // namespace mlsr
