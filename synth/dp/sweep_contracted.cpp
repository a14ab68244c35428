// Declared in synth/dp/dp_workspace.hpp: the separable and block kernels
// (common/abstraction/separable_abstraction.hpp, common/abstraction/block_abstraction.hpp).
#include <omp.h>

#include <algorithm>
#include <type_traits>

#include "synth/dp/bellman_rule.hpp"
#include "synth/dp/dp_workspace.hpp"

namespace mlsr {
namespace dp {
namespace {

// The sweep on a contracted abstraction, input by input: the expectations of all cells for
// one input come from whole-array contractions (the two share the contract of
// expectation(u, values, K, out, scratch)). Inputs are visited in ascending order, so the
// choices (and ties) are those of the exact sweep.
template <class Contracted>
SweepChange sweep_by_contraction(Workspace& w, const Contracted& fast, FastBuffers& buffers,
                                 const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate) {
  const int LA = w.L * w.A;
  if (!evaluate) std::fill(w.best.begin(), w.best.end(), -1.0);
  bool visited = false;  // an input's expectation was taken in this sweep
  // Separable: the stage groups whose shared stages this sweep has computed (the first input
  // of a group computes them, the others reuse them: W is unchanged within a sweep).
  std::vector<std::uint8_t> group_done;
  if constexpr (std::is_same_v<Contracted, SeparableAbstraction>) group_done.assign(static_cast<size_t>(fast.num_stage_groups), 0);
  for (int u = 0; u < w.M; ++u) {
    if (evaluate && !w.input_used[static_cast<size_t>(u)]) continue;
    // W (w.read()) is not written during the sweep: after the first input it is unchanged.
    if constexpr (std::is_same_v<Contracted, BlockAbstraction>)
      fast.expectation(u, w.read(), LA, buffers.expectation.data(), buffers.scratch.data(), w.threads, visited);
    else
      fast.expectation(u, w.read(), LA, buffers.expectation.data(), buffers.scratch.data(), w.threads);
    if constexpr (std::is_same_v<Contracted, SeparableAbstraction>) {
      const auto group = static_cast<size_t>(fast.stage_group[static_cast<size_t>(u)]);
      w.multiply_adds += fast.input_multiply_adds(u, LA, !fast.share_stages || !group_done[group]);
      group_done[group] = 1;
    }
    visited = true;
    const double* E = buffers.expectation.data();
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
    for (std::int64_t cell = 0; cell < w.N; ++cell) {
      if (!w.cell_any[static_cast<size_t>(cell)]) continue;
      const double* acc = E + cell * LA;
      if (!evaluate && u > 0 && all_zero(acc, LA))
        fold_zero_candidates(w, cell, u, row_cost(w, fast.slack), delta, layers, w.best.data() + w.at(cell, 0, 0));
      else
        fold_candidates(w, cell, u, acc, row_cost(w, fast.slack), delta, layers, evaluate, w.best.data() + w.at(cell, 0, 0));
    }
  }
  return swap_values_and_measure_change(w);
}

}  // namespace

SweepChange sweep_contracted(Workspace& w, const SeparableAbstraction& fast, FastBuffers& buffers,
                             const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate) {
  return sweep_by_contraction(w, fast, buffers, delta, layers, evaluate);
}

SweepChange sweep_contracted(Workspace& w, const BlockAbstraction& fast, FastBuffers& buffers,
                             const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate) {
  return sweep_by_contraction(w, fast, buffers, delta, layers, evaluate);
}

}  // namespace dp
}  // namespace mlsr
