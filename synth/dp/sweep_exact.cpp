// Declared in synth/dp/dp_workspace.hpp: the kernels on the exact sparse rows
// (common/abstraction/abstraction.hpp).
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "synth/dp/bellman_rule.hpp"
#include "synth/dp/dp_workspace.hpp"

namespace mlsr {
namespace dp {
namespace {

// acc[k] = Σ_e probs[e] · W[cols[e]·K + k]: one sparse row against K value
// vectors; K fixed at compile time for the common sizes (unrolled, vectorised).
template <int K>
inline void gather_row(const std::int32_t* cols, const double* probs, std::int32_t count, const double* W,
                       double* acc) {
  // Four partial sums (entry index mod 4) keep the multiply-adds independent, so the
  // row streams at memory speed instead of waiting on one dependency chain.
  double s0[K] = {}, s1[K] = {}, s2[K] = {}, s3[K] = {};
  std::int32_t e = 0;
  for (; e + 4 <= count; e += 4) {
    const double* w0 = W + static_cast<std::int64_t>(cols[e]) * K;
    const double* w1 = W + static_cast<std::int64_t>(cols[e + 1]) * K;
    const double* w2 = W + static_cast<std::int64_t>(cols[e + 2]) * K;
    const double* w3 = W + static_cast<std::int64_t>(cols[e + 3]) * K;
    for (int k = 0; k < K; ++k) {
      s0[k] += probs[e] * w0[k];
      s1[k] += probs[e + 1] * w1[k];
      s2[k] += probs[e + 2] * w2[k];
      s3[k] += probs[e + 3] * w3[k];
    }
  }
  for (; e < count; ++e) {
    const double* wr = W + static_cast<std::int64_t>(cols[e]) * K;
    for (int k = 0; k < K; ++k) s0[k] += probs[e] * wr[k];
  }
  for (int k = 0; k < K; ++k) acc[k] = (s0[k] + s1[k]) + (s2[k] + s3[k]);
}

inline void gather_row_any(int K, const std::int32_t* cols, const double* probs, std::int32_t count, const double* W,
                           double* acc) {
  std::fill(acc, acc + K, 0.0);
  for (std::int32_t e = 0; e < count; ++e) {
    const double p = probs[e];
    const double* wrow = W + static_cast<std::int64_t>(cols[e]) * K;
    for (int k = 0; k < K; ++k) acc[k] += p * wrow[k];
  }
}

inline void gather(int LA, const std::int32_t* cols, const double* probs, std::int32_t count, const double* W,
                   double* acc) {
  switch (LA) {
    case 1: gather_row<1>(cols, probs, count, W, acc); break;
    case 2: gather_row<2>(cols, probs, count, W, acc); break;
    case 4: gather_row<4>(cols, probs, count, W, acc); break;
    default: gather_row_any(LA, cols, probs, count, W, acc);
  }
}

// Phase 2: does some slot of the cell (base = w.at(cell, 0, 0)) use input u?
inline bool slot_uses_input(const Workspace& w, std::int64_t base, int u) {
  for (int k = 0; k < w.L * w.A; ++k)
    if (w.present[static_cast<size_t>(base + k)] && w.choice_input[static_cast<size_t>(base + k)] == u) return true;
  return false;
}

}  // namespace

// One Gauss–Seidel sweep on the exact abstraction (`evaluate` false: optimise and
// update the choices; true: the stored choices only), serial, cell by cell: each
// cell's new values and its W are used at once by the cells after it. Every value
// used for a cell is either its pre-sweep value or a new value of an earlier cell,
// so a monotone sweep (no value decreased) certifies the new values just as a
// monotone Jacobi sweep does (docs/solver.md).
SweepChange sweep_exact_gauss_seidel(Workspace& w, const Abstraction& abs, const Dfa& dfa,
                                     const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                     const LayerStructure& layers, bool evaluate) {
  const int LA = w.L * w.A;
  SweepChange result;
  std::swap(w.difference, w.previous_difference);
  std::vector<double> acc(static_cast<size_t>(LA)), best(static_cast<size_t>(LA));
  std::int64_t terms = 0;  // row entries gathered (each one multiply-add per value vector)
  for (std::int64_t cell = 0; cell < w.N; ++cell) {
    const std::int64_t base = w.at(cell, 0, 0);
    if (!w.cell_any[static_cast<size_t>(cell)]) continue;
    if (!evaluate) std::fill(best.begin(), best.end(), -1.0);
    for (int u = 0; u < w.M; ++u) {
      if (evaluate && !slot_uses_input(w, base, u)) continue;
      const TransitionMatrix& P = abs.transitions[static_cast<size_t>(u)];
      const std::int32_t begin = P.outerIndexPtr()[cell], end = P.outerIndexPtr()[cell + 1];
      gather(LA, P.innerIndexPtr() + begin, P.valuePtr() + begin, end - begin, w.W.data(), acc.data());
      terms += end - begin;
      fold_candidates(w, cell, u, acc.data(), row_cost(w, rounding_slack(end - begin, abs.state_dim)), delta, layers,
                      evaluate, best.data());
    }
    for (int k = 0; k < LA; ++k) {
      const auto slot = static_cast<size_t>(base + k);
      const double d = w.V_next[slot] - w.V[slot];
      w.difference[slot] = d;
      result.change = std::max(result.change, std::abs(d));
      if (d < 0.0) result.monotone = false;
      if (d > 0.0) result.antitone = false;
      w.V[slot] = w.V_next[slot];
    }
    successor_minimum_at(w, dfa, successors, cell);
  }
  w.multiply_adds += static_cast<double>(terms) * LA;
  return result;  // serial, one process: nothing to reduce
}

// Jacobi on the exact abstraction, input by input: each thread streams a contiguous
// block of one input's matrix at a time (two read streams instead of two per input),
// which is what memory bandwidth wants. Inputs ascend, so choices and ties are those
// of the cell-by-cell sweep.
SweepChange sweep_exact_by_input(Workspace& w, const Abstraction& abs, const Eigen::MatrixXd& delta,
                                 const LayerStructure& layers, bool evaluate) {
  const int LA = w.L * w.A;
  if (!evaluate) std::fill(w.best.begin(), w.best.end(), -1.0);
  std::int64_t terms = 0;  // row entries gathered (each one multiply-add per value vector)
#pragma omp parallel num_threads(w.threads) if (w.N >= w.min_parallel_cells) reduction(+ : terms)
  {
    std::vector<double> acc(static_cast<size_t>(LA));
    for (int u = 0; u < w.M; ++u) {
      if (evaluate && !w.input_used[static_cast<size_t>(u)]) continue;
      const TransitionMatrix& P = abs.transitions[static_cast<size_t>(u)];
      const std::int32_t* outer = P.outerIndexPtr();
#pragma omp for schedule(static)
      for (std::int64_t cell = 0; cell < w.N; ++cell) {
        if (!w.cell_any[static_cast<size_t>(cell)]) continue;
        const std::int64_t base = w.at(cell, 0, 0);
        if (evaluate && !slot_uses_input(w, base, u)) continue;
        const std::int32_t begin = outer[cell], end = outer[cell + 1];
        gather(LA, P.innerIndexPtr() + begin, P.valuePtr() + begin, end - begin, w.read(), acc.data());
        terms += end - begin;
        fold_candidates(w, cell, u, acc.data(), row_cost(w, rounding_slack(end - begin, abs.state_dim)), delta,
                        layers, evaluate, w.best.data() + base);
      }
    }
  }
  w.multiply_adds += static_cast<double>(terms) * LA;
  return swap_values_and_measure_change(w);
}

}  // namespace dp
}  // namespace mlsr
