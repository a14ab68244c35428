#include "synth/dp/robust_dp.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <type_traits>

#include "common/files/best_layer.hpp"
#include "common/core/error.hpp"
#include "common/core/interruption.hpp"
#include "common/core/rounding_slack.hpp"
#include "synth/dp/gmres.hpp"
#include "synth/dp/thread_chooser.hpp"

namespace mlsr {
namespace {

using Clock = std::chrono::steady_clock;

// Dense working state in the layout the kernel wants: per cell, L × A values
// (A = number of active DFA states), contiguous.
struct Workspace {
  int L = 0, A = 0, Q = 0, M = 0;
  std::int64_t N = 0;
  std::vector<int> active_states;  // a → q
  std::vector<int> active_index;   // q → a or -1
  std::vector<double> V, V_next;   // N × L × A
  // Change of the last sweep and of the one before (per slot), for the extrapolation;
  // the last certified values and choices, restored when an extrapolation fails its check.
  std::vector<double> difference, previous_difference, saved_V;
  std::vector<std::int32_t> saved_input, saved_layer;
  std::vector<double> W;           // N × L × A: min over Q⁺ of v
  std::vector<double> W_read;      // distributed: W on the cells the kernel reads (DpCommunication)
  std::vector<std::int32_t> choice_input, choice_layer;  // N × L × A
  std::vector<std::int32_t> previous_input, previous_layer;  // the choices before this sweep (the incumbents)
  std::vector<std::uint8_t> present;                     // N × L × A
  std::vector<std::uint8_t> cell_any;                    // N: some layer exists here
  std::vector<double> best;                              // N × L × A: fast modes' running maximum
  std::vector<std::uint8_t> input_used;                  // M: some slot's choice is this input
  const std::vector<std::uint8_t>* inside = nullptr;     // fast modes: W is 0 at cells not inside X
  std::int64_t min_parallel_cells = 0;
  const DpCommunication* communication = nullptr;
  // The upper operator T̂ (docs/solver.md, interval check): expectations rounded up
  // (cost δ_ij − slack − cost_floor) instead of down.
  bool upper = false;
  // The linear evaluation of the current policy (policy steps, docs/solver.md): the
  // kernels in `evaluate` mode write Σ P·W (linear) or Σ P·W − cost − margin (affine)
  // without the clamp, and 0 at the frozen slots (clamped to 0 where linearised); W comes
  // from a vector by `selector` (per W slot: a V slot, or −1 for the constant 0, −2 for
  // the constant 1, which the linear part reads as 0).
  bool linear = false, affine = false;
  // A fixed policy (evaluate_robust_policy): every sweep evaluates the stored choices (T̃^μ).
  bool fixed = false;
  // The controller's layer after a step (evaluate_robust_policy with controller_values): per W
  // slot (x̂', j, b) the layer k ≤ j the controller takes there (BestLayer over the stored values),
  // −1 for none; empty: the best layer k ≤ j by the iterate itself (the DP's operator).
  std::vector<std::int8_t> controller_layer;
  // The worst-case probability of a run still undecided (RobustDpSettings::undecided): W is the
  // maximum over Q⁺ of the values at active successors (0 at accepting, sink, no layer).
  bool undecided = false;
  bool unit = false;  // linear part + 1 (the expected number of steps of the policy, for the interval check)
  double margin = 0.0;
  std::vector<std::int64_t> selector;
  std::vector<std::uint8_t> frozen;

  const double* read() const { return W_read.empty() ? W.data() : W_read.data(); }
  std::int64_t at(std::int64_t cell, int layer, int a) const {
    return (cell * L + layer) * A + a;
  }
};

// The element-wise maximum over all ranks of a distributed run (nothing for one process).
// Every global decision of the solver (stopping, the monotone checks, the gap) is a max over
// slots — each thread and rank reduces its own slots, then this — so that it does not depend
// on the thread or rank count. (No decision is taken from a sum over slots; a sum would be
// formed per axis-0 row, rows in ascending order, through DpCommunication::sum_rows.)
void global_max(const Workspace& w, double* values, int count) {
  if (w.communication) w.communication->max(values, count);
}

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

// For the upper candidate: per active state a (index into active_states), the length of
// the longest chain of strongly connected components of active DFA states that starts at
// a's component (0 when every active successor of a is in a's own component). A value at
// q depends on q's own component and on components of smaller depth only, so a margin
// τ·(1 + depth) decreases along every transition out of a component (docs/solver.md).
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

// Below this tolerance the default margin κ = tolerance/1000 would be within the rounding of
// one sweep (~1e-13 on values near 1), so a check could not pass: no policy steps.
constexpr double min_policy_tolerance = 1e-9;

// The interval check's first start after a policy step adds this many times the error estimate
// q·Δ (docs/solver.md): 4, 16 and 64 measured on seven problems, 16 the fewest sweeps and
// smallest gaps together.
constexpr double upper_step_safety = 16.0;

// Whether some active DFA state can return to itself (one step or more). Without such a
// cycle the values are exact after one sweep per state of the longest chain, and a
// policy step would only cost sweeps.
bool has_active_cycle(const Dfa& dfa, const std::vector<int>& active_states, const std::vector<int>& active_index) {
  const auto A = active_states.size();
  const std::vector<std::uint8_t> reach = active_reachability(dfa, active_states, active_index);
  for (size_t a = 0; a < A; ++a)
    if (reach[a * A + a]) return true;
  return false;
}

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
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
  for (std::int64_t cell = 0; cell < w.N; ++cell) successor_minimum_at(w, dfa, successors, cell);
}

// The selectors of the linear evaluation at the current V (policy steps): per W slot
// (x̂', j, q) the slot (x̂', k, q') that attains min over q' ∈ Q⁺ of max over k ≤ j in W
// (first in the order of successor_minimum_at), or a constant: −1 (0: sink, empty Q⁺,
// no layer present, outside X), −2 (1: accepting). frozen: present slots whose value is
// 0 (their clamp is active; the linear evaluation keeps them at 0).
void build_selectors(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors) {
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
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
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
  for (std::int64_t k = 0; k < n; ++k) {
    const std::int64_t sel = w.selector[static_cast<size_t>(k)];
    w.W[static_cast<size_t>(k)] = sel >= 0 ? x[static_cast<size_t>(sel)] : (sel == -2 ? one : 0.0);
  }
}

// The value of one candidate (û, j): clip01(expectation − cost), cost = δ_ij + rounding
// slack + cost_floor (common/core/rounding_slack.hpp).
inline double candidate_value(double expectation, double cost) { return std::clamp(expectation - cost, 0.0, 1.0); }

// The value of a slot's stored choice in `evaluate` mode: candidate_value, or in a linear
// sweep of a policy step the unclamped linear or affine part (Workspace::linear).
inline double evaluated_value(const Workspace& w, size_t slot, double expectation, double cost) {
  if (!w.linear) return candidate_value(expectation, cost);
  if (w.frozen[slot]) return 0.0;
  if (w.unit) return expectation + 1.0;
  return w.affine ? expectation - cost - w.margin : expectation;
}

// The tie-break rule of the choice (û, j) (SPEC §6), the only implementation (the layer
// after a step has its own, common/files/best_layer.hpp): candidates are offered in
// input-then-layer order; one replaces the running best when it is strictly better,
// or when it equals it and is the incumbent (the choice before this sweep) — so the
// previous choice wins ties and otherwise the lowest (û, j) does.
inline bool candidate_wins(double candidate, double best, bool incumbent) {
  return candidate > best || (incumbent && candidate == best);
}

// Folds the candidates of input u at one cell into V_next and the choices.
// acc: L × A expectations (nullptr: all 0); best: L × A running maxima of
// this sweep (phase 1 only). Phase 2 (`evaluate`) only evaluates the stored choice.
inline void fold_candidates(Workspace& w, std::int64_t cell, int u, const double* acc, double slack,
                            const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate,
                            double* best) {
  const std::int64_t base = w.at(cell, 0, 0);
  for (int i = 0; i < w.L; ++i) {
    for (int a = 0; a < w.A; ++a) {
      const auto slot = static_cast<size_t>(base + i * w.A + a);
      if (!w.present[slot]) continue;
      auto candidate = [&](int j) {
        const double e = acc ? acc[j * w.A + a] : 0.0;
        return candidate_value(e, delta(i, j) + slack);
      };
      if (evaluate) {
        if (w.choice_input[slot] == u) {
          const int j = w.choice_layer[slot];
          w.V_next[slot] = evaluated_value(w, slot, acc ? acc[j * w.A + a] : 0.0, delta(i, j) + slack);
        }
        continue;
      }
      auto consider = [&](int j) {
        const double c = candidate(j);
        const bool incumbent = w.previous_input[slot] == u && w.previous_layer[slot] == j;
        double& b = best[i * w.A + a];
        if (candidate_wins(c, b, incumbent)) {
          b = c;
          w.V_next[slot] = c;
          w.choice_input[slot] = u;
          w.choice_layer[slot] = j;
        }
      };
      if (layers.switching == SwitchingMode::fixed) {
        consider(layers.fixed_next[static_cast<size_t>(i)][static_cast<size_t>(cell)]);
      } else {
        for (int j = 0; j < w.L; ++j) consider(j);
      }
    }
  }
}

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

// What one sweep did to the values: the sup-norm change and whether no slot
// decreased (monotone: V_before ≤ V_after everywhere — the certificate of the
// new values, docs/solver.md). w.difference holds V_after − V_before per slot
// afterwards; w.previous_difference the change of the sweep before.
struct SweepChange {
  double change = 0.0;
  bool monotone = true;   // no slot decreased
  bool antitone = true;   // no slot increased (the upper check: T̂(U) ≤ U)
};

// The cost of a row besides δ_ij: its rounding slack and the floor that makes c_min > 0
// (lower operator T̃). For the upper operator T̂ both are given back: the expectation is
// rounded up by its slack, and the floor covers the rounding of the subtraction itself,
// so that T̂ ≥ T_δ (docs/solver.md).
inline double row_cost(const Workspace& w, double slack) { return w.upper ? -(slack + cost_floor) : slack + cost_floor; }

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
  for (std::int64_t cell = 0; cell < w.N; ++cell) {
    const std::int64_t base = w.at(cell, 0, 0);
    if (!w.cell_any[static_cast<size_t>(cell)]) continue;
    if (!evaluate) std::fill(best.begin(), best.end(), -1.0);
    for (int u = 0; u < w.M; ++u) {
      if (evaluate && !slot_uses_input(w, base, u)) continue;
      const TransitionMatrix& P = abs.transitions[static_cast<size_t>(u)];
      const std::int32_t begin = P.outerIndexPtr()[cell], end = P.outerIndexPtr()[cell + 1];
      gather(LA, P.innerIndexPtr() + begin, P.valuePtr() + begin, end - begin, w.W.data(), acc.data());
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
  return result;  // serial, one process: nothing to reduce
}

// After a Jacobi sweep: the change V_next − V (per slot and its sup norm), and V ← V_next.
SweepChange swap_values_and_measure_change(Workspace& w) {
  double change = 0.0;
  int decreased = 0, increased = 0;
  std::swap(w.difference, w.previous_difference);
#pragma omp parallel for reduction(max : change) reduction(| : decreased, increased) schedule(static) if (w.N >= w.min_parallel_cells)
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


// Jacobi on the exact abstraction, input by input: each thread streams a contiguous
// block of one input's matrix at a time (two read streams instead of two per input),
// which is what memory bandwidth wants. Inputs ascend, so choices and ties are those
// of the cell-by-cell sweep.
SweepChange sweep_exact_by_input(Workspace& w, const Abstraction& abs, const Eigen::MatrixXd& delta,
                                 const LayerStructure& layers, bool evaluate) {
  const int LA = w.L * w.A;
  if (!evaluate) std::fill(w.best.begin(), w.best.end(), -1.0);
#pragma omp parallel if (w.N >= w.min_parallel_cells)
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
        fold_candidates(w, cell, u, acc.data(), row_cost(w, rounding_slack(end - begin, abs.state_dim)), delta,
                        layers, evaluate, w.best.data() + base);
      }
    }
  }
  return swap_values_and_measure_change(w);
}

// The same sweep on a fast abstraction, input by input: the expectations of
// all cells for one input come from whole-array contractions (separable) or
// one convolution per sweep and a lookup (snapped). Inputs are visited in
// ascending order, so the choices (and ties) are those of the exact sweep.
struct FastBuffers {
  std::vector<double> expectation, scratch;  // separable: N × LA; snapped: workspace_cells × LA
};

template <class Fast>
SweepChange sweep_fast(Workspace& w, const Fast& fast, FastBuffers& buffers, const Eigen::MatrixXd& delta,
                       const LayerStructure& layers, bool evaluate) {
  const int LA = w.L * w.A;
  if constexpr (std::is_same_v<Fast, SnappedAbstraction>) {
    // One convolution, then cell by cell (one parallel loop): each input's
    // expectations are a row of G.
    fast.convolve(w.read(), LA, buffers.expectation.data(), buffers.scratch.data());
    const double* G = buffers.expectation.data();
    std::vector<double> cost(static_cast<size_t>(w.L * w.L));  // δ_ij + s + floor
    for (int i = 0; i < w.L; ++i)
      for (int j = 0; j < w.L; ++j) cost[static_cast<size_t>(i * w.L + j)] = delta(i, j) + row_cost(w, fast.slack);
#pragma omp parallel if (w.N >= w.min_parallel_cells)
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
        const bool fixed = layers.switching == SwitchingMode::fixed;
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
            const int j_first = fixed ? layers.fixed_next[static_cast<size_t>(i)][static_cast<size_t>(cell)] : 0;
            const int j_end = fixed ? j_first + 1 : w.L;
            for (int a = 0; a < w.A; ++a) {
              const int k = i * w.A + a;
              if (!w.present[static_cast<size_t>(base + k)]) continue;
              const std::int32_t incumbent_input = w.choice_input[static_cast<size_t>(base + k)];
              const std::int32_t incumbent_layer = w.choice_layer[static_cast<size_t>(base + k)];
              double b = best[static_cast<size_t>(k)];
              for (int j = j_first; j < j_end; ++j) {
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
  } else {
    // Separable and block: all cells' expectations for one input come from the contractions.
    if (!evaluate) std::fill(w.best.begin(), w.best.end(), -1.0);
    for (int u = 0; u < w.M; ++u) {
      if (evaluate && !w.input_used[static_cast<size_t>(u)]) continue;
      fast.expectation(u, w.read(), LA, buffers.expectation.data(), buffers.scratch.data());
      const double* E = buffers.expectation.data();
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
      for (std::int64_t cell = 0; cell < w.N; ++cell) {
        if (!w.cell_any[static_cast<size_t>(cell)]) continue;
        fold_candidates(w, cell, u, E + cell * LA, row_cost(w, fast.slack), delta, layers, evaluate,
                        w.best.data() + w.at(cell, 0, 0));
      }
    }
    return swap_values_and_measure_change(w);
  }
}

// The method-specific part of a DP run.
struct ExactKernel {
  const Abstraction& abstraction;
  bool gauss_seidel;
};

// Extrapolation of a monotone, geometrically converging iteration (docs/solver.md):
// with the last two changes d₂ (this sweep) and d₁ (the one before), slot by slot
// r = min(d₂/d₁, ρ) (ρ the sup-norm ratio, < 1) and V += θ·r/(1 − r)·d₂ (Aitken's
// geometric tail, damped by θ < 1), clipped to 1. The next sweep is its check.
void extrapolate(Workspace& w, double rho, double theta) {
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
  for (size_t k = 0; k < w.V.size(); ++k) {
    const double d2 = w.difference[k], d1 = w.previous_difference[k];
    if (!(d2 > 0.0 && d1 > 0.0)) continue;
    const double r = std::min(d2 / d1, rho);
    w.V[k] = std::min(1.0, w.V[k] + theta * r / (1.0 - r) * d2);
  }
}

// The active DFA states (a → q) and their indices (q → a, or −1).
void index_active_states(const Dfa& dfa, std::vector<int>& active_states, std::vector<int>& active_index) {
  active_states.clear();
  active_index.assign(static_cast<size_t>(dfa.num_states), -1);
  for (int q = 0; q < dfa.num_states; ++q)
    if (dfa.is_active(q)) {
      active_index[static_cast<size_t>(q)] = static_cast<int>(active_states.size());
      active_states.push_back(q);
    }
}

}  // namespace

bool policy_steps_can_run(const Dfa& dfa, const RobustDpSettings& settings) {
  std::vector<int> active_states, active_index;
  index_active_states(dfa, active_states, active_index);
  return settings.policy_steps && !active_states.empty() && has_active_cycle(dfa, active_states, active_index) &&
         (settings.policy_margin != 0.0 || settings.tolerance >= min_policy_tolerance);
}

namespace {

// Loads a fixed policy and its start values into the workspace (evaluate_robust_policy).
void load_fixed_policy(Workspace& w, const FixedPolicy& policy) {
  const auto total = static_cast<size_t>(w.L) * static_cast<size_t>(w.Q) * static_cast<size_t>(w.N);
  ensure(policy.input && policy.next_layer && policy.input->size() == total && policy.next_layer->size() == total &&
             (!policy.start || policy.start->size() == total),
         "a fixed policy has L × Q × cells entries");
  ensure(!policy.controller_values || policy.controller_values->size() == total,
         "the controller's values have L × Q × cells entries");
  w.fixed = true;
  w.input_used.assign(static_cast<size_t>(w.M), 0);
  for (std::int64_t cell = 0; cell < w.N; ++cell)
    for (int i = 0; i < w.L; ++i)
      for (int a = 0; a < w.A; ++a) {
        const auto slot = static_cast<size_t>(w.at(cell, i, a));
        if (!w.present[slot]) continue;
        const auto k = static_cast<size_t>((static_cast<std::int64_t>(i) * w.Q + w.active_states[static_cast<size_t>(a)]) * w.N + cell);
        const std::int32_t u = (*policy.input)[k], j = (*policy.next_layer)[k];
        ensure(u >= 0 && u < w.M && j >= 0 && j < w.L, "a fixed policy chooses an input and a layer at every slot");
        w.choice_input[slot] = u;
        w.choice_layer[slot] = j;
        w.input_used[static_cast<size_t>(u)] = 1;
        if (policy.start) w.V[slot] = std::clamp((*policy.start)[k], 0.0, 1.0);
      }
  if (w.communication) {  // input_used decides which inputs a sweep visits: the same on every rank
    std::vector<double> used(w.input_used.begin(), w.input_used.end());
    global_max(w, used.data(), w.M);
    for (int u = 0; u < w.M; ++u) w.input_used[static_cast<size_t>(u)] = used[static_cast<size_t>(u)] > 0.0 ? 1 : 0;
  }
  if (!policy.controller_values) return;
  // The controller's layer after a step, from the values it runs by (common/files/best_layer.hpp).
  w.controller_layer.assign(w.V.size(), -1);
  for (std::int64_t cell = 0; cell < w.N; ++cell)
    for (int j = 0; j < w.L; ++j)
      for (int b = 0; b < w.A; ++b) {
        BestLayer best;
        for (int k = 0; k <= j; ++k)
          if (w.present[static_cast<size_t>(w.at(cell, k, b))])
            best.offer(k, (*policy.controller_values)[static_cast<size_t>(
                              (static_cast<std::int64_t>(k) * w.Q + w.active_states[static_cast<size_t>(b)]) * w.N + cell)]);
        w.controller_layer[static_cast<size_t>(w.at(cell, j, b))] = static_cast<std::int8_t>(best.layer);
      }
}

// One run of the DP (run_dp below): the workspace and its stages, each a member function with
// its contract. The stages run in this order (run()):
//   allocate          the workspace for L × active DFA states × cells, the kernel's buffers
//   certify_start     (a fixed policy with start values only) lowers the start until a sweep
//                     from it is monotone
//   value_iteration   phase 1: sweeps from V ≡ 0, with extrapolation and policy steps, each
//                     kept only when the next sweep is monotone; returns `certified`
//   upper_check       (settings.upper_bound) the interval check: U′ ≥ the optimal value
//   policy_evaluation (not certified, or forced) phase 2: the stored policy from V ≡ 0
//   write_result      the values, choices and U′ by (layer, DFA state, cell)
// The numbers and their order of operations are those of the single function this replaced.
template <class Kernel>
class DpRun {
 public:
  static constexpr bool exact = std::is_same_v<Kernel, ExactKernel>;

  DpRun(const Kernel& the_kernel, std::int64_t the_num_cells, int the_num_inputs, const Dfa& the_dfa,
        const std::vector<EpsilonSuccessors>& the_successors, const Eigen::MatrixXd& the_delta,
        const LayerStructure& the_layers, const RobustDpSettings& the_settings, const FixedPolicy* the_fixed)
      : kernel(the_kernel),
        num_cells(the_num_cells),
        num_inputs(the_num_inputs),
        dfa(the_dfa),
        successors(the_successors),
        delta(the_delta),
        layers(the_layers),
        settings(the_settings),
        fixed(the_fixed),
        start(Clock::now()) {}
  DpRun(const DpRun&) = delete;  // the GMRES operator's callbacks hold `this`
  DpRun& operator=(const DpRun&) = delete;

  RobustDpResult run() {
    allocate();
    if (w.A > 0) {
      if (w.fixed && fixed->start && !w.undecided) certify_start();
      result.certified = value_iteration();
      if (w.undecided) result.largest_value = largest_value();
      if (settings.upper_bound && result.certified && !w.fixed) upper_check();
      if ((!result.certified && !w.undecided) || settings.force_policy_evaluation) {
        w.input_used.assign(static_cast<size_t>(w.M), 0);
        for (size_t k = 0; k < w.present.size(); ++k)
          if (w.present[k] && w.choice_input[k] >= 0) w.input_used[static_cast<size_t>(w.choice_input[k])] = 1;
        policy_evaluation();
      } else {
        result.evaluation_converged = true;
      }
    } else {
      result.converged = result.evaluation_converged = result.certified = true;
    }
    write_result();
    return std::move(result);
  }

 private:
  // Phase 1's pending check: the sweep after an extrapolation or a policy step decides it.
  enum class Pending { none, extrapolation, policy };

  // The state of phase 1 between its sweeps (value_iteration and its helpers).
  struct IterationState {
    bool certified = true;
    Pending checking = Pending::none;
    double theta = 0.0, previous_change = -1.0, previous_ratio = -1.0;
    int plain = 0;  // plain monotone sweeps since the last extrapolation check (or restore)
    std::int64_t policy_wait = 0, policy_backoff = 8;  // sweeps until a policy step may be taken again
    // The changes of the last consecutive plain monotone sweeps (reset by every check): the rate
    // of value iteration alone, (d_k / d_{k−4})^{1/4}, decides whether a policy step is worth it.
    static constexpr int run_window = 5;
    double run[run_window] = {};
    int run_count = 0;
  };

  // Sizes the workspace (every slot absent, V ≡ 0), the buffers of the kernel, of policy
  // steps and of save/restore; marks the present slots; loads a fixed policy; sets up the
  // thread choice and the GMRES operator of policy steps.
  void allocate() {
    w.L = layers.num_layers;
    w.Q = dfa.num_states;
    w.N = num_cells;
    w.M = num_inputs;
    w.min_parallel_cells = settings.min_parallel_cells;
    w.communication = settings.communication;
    ensure(static_cast<int>(successors.size()) == w.L, "one Q⁺ table per layer");
    ensure(delta.rows() == w.L && delta.cols() == w.L, "δ is L × L");
    index_active_states(dfa, w.active_states, w.active_index);
    w.A = static_cast<int>(w.active_states.size());
    const auto size = static_cast<size_t>(w.N * w.L * w.A);
    w.V.assign(size, 0.0);
    w.V_next.assign(size, 0.0);
    w.W.assign(size, 0.0);
    w.difference.assign(size, 0.0);
    w.previous_difference.assign(size, 0.0);
    w.choice_input.assign(size, -1);
    w.choice_layer.assign(size, -1);
    w.present.assign(size, 0);
    w.cell_any.assign(static_cast<size_t>(w.N), 0);
    // Policy steps need reproducible sums over whole axis-0 rows (DpCommunication::sum_rows).
    row_cells = settings.row_cells > 0 ? settings.row_cells : std::max<std::int64_t>(w.N, 1);
    policy_steps = policy_steps_can_run(dfa, settings) && w.N > 0 && w.N % row_cells == 0 &&
                   (!settings.communication || settings.row_cells > 0);
    if (policy_steps) {
      w.selector.assign(size, -1);
      w.frozen.assign(size, 0);
      w.input_used.assign(static_cast<size_t>(w.M), 0);
    }
    if (settings.extrapolate || settings.upper_bound || policy_steps) {
      w.saved_V.assign(size, 0.0);
      w.saved_input.assign(size, -1);
      w.saved_layer.assign(size, -1);
    }
    comm = settings.communication;
    if (comm) w.W_read.assign(static_cast<size_t>(comm->read_cells * w.L * w.A), 0.0);
    if constexpr (exact) {
      ensure(!comm || !kernel.gauss_seidel, "a distributed DP runs Jacobi sweeps");
      if (!kernel.gauss_seidel) w.best.assign(size, -1.0);
    } else {
      w.inside = &kernel.inside;
      if constexpr (!std::is_same_v<Kernel, SnappedAbstraction>) w.best.assign(size, -1.0);  // separable, block
      std::int64_t buffer_rows = w.N;
      if constexpr (std::is_same_v<Kernel, SnappedAbstraction>) buffer_rows = kernel.workspace_cells;
      if constexpr (!std::is_same_v<Kernel, SnappedAbstraction>)
        buffer_rows = std::max(buffer_rows, kernel.workspace_cells);  // a slab's read rows
      buffers.expectation.assign(static_cast<size_t>(buffer_rows * w.L * w.A), 0.0);
      buffers.scratch.assign(static_cast<size_t>(buffer_rows * w.L * w.A), 0.0);
    }
    for (std::int64_t cell = 0; cell < w.N; ++cell)
      for (int i = 0; i < w.L; ++i)
        for (int a = 0; a < w.A; ++a)
          if (layers.present(i, cell, w.active_states[static_cast<size_t>(a)])) {
            w.present[static_cast<size_t>(w.at(cell, i, a))] = 1;
            w.cell_any[static_cast<size_t>(cell)] = 1;
          }
    if (fixed) load_fixed_policy(w, *fixed);
    if (settings.stop_values) {
      ensure(settings.stop_values->size() == static_cast<size_t>(w.L) * static_cast<size_t>(w.Q) * static_cast<size_t>(w.N),
             "the stop values have L × Q × cells entries");
      stop_target.assign(size, 0.0);
      for (std::int64_t cell = 0; cell < w.N; ++cell)
        for (int i = 0; i < w.L; ++i)
          for (int a = 0; a < w.A; ++a)
            stop_target[static_cast<size_t>(w.at(cell, i, a))] = (*settings.stop_values)[static_cast<size_t>(
                (static_cast<std::int64_t>(i) * w.Q + w.active_states[static_cast<size_t>(a)]) * w.N + cell)];
    }
    if (settings.undecided) {
      ensure(fixed && fixed->controller_values && fixed->start, "the undecided probability is of a fixed policy, from a start");
      w.undecided = w.upper = true;  // expectations rounded up: an upper bound of the probability
    }

    result.num_layers = w.L;
    result.num_states = w.Q;
    result.num_cells = w.N;
    chooser = ThreadChooser(settings.adaptive_threads && w.N >= w.min_parallel_cells ? most_threads : 1);
    rows = policy_steps ? w.N / row_cells : 0;
    kappa = settings.policy_margin != 0.0 ? settings.policy_margin : 1e-3 * settings.tolerance;
    step_margin = kappa;
    set_up_linear_operator();
  }

  // One sweep of the kernel: T̃ (or T̃^μ when `evaluate` or the policy is fixed; the linear
  // part when w.linear) from V into V_next, then V ↔ V_next; the change it made.
  SweepChange kernel_sweep(bool evaluate) {
    evaluate = evaluate || w.fixed;  // a fixed policy: T̃^μ in place of T̃
    if (!w.linear) build_successor_minimum(w, dfa, successors);
    if (comm) comm->exchange(w.W.data(), w.L * w.A, w.W_read.data());
    if (!evaluate) {
      w.previous_input = w.choice_input;  // same size: no allocation after the first sweep
      w.previous_layer = w.choice_layer;
    }
    if constexpr (exact)
      return kernel.gauss_seidel && !w.linear
                 ? sweep_exact_gauss_seidel(w, kernel.abstraction, dfa, successors, delta, layers, evaluate)
                 : sweep_exact_by_input(w, kernel.abstraction, delta, layers, evaluate);
    else
      return sweep_fast(w, kernel, buffers, delta, layers, evaluate);
  }

  // kernel_sweep between interruption checks, with the measured thread count.
  SweepChange sweep(bool evaluate) {
    check_interruption();  // between sweeps: a stop leaves no half-updated values behind
    const int threads = chooser.next();
    if (threads != current_threads) omp_set_num_threads(current_threads = threads);
    const auto sweep_start = Clock::now();
    // Jacobi sweeps reduce their change and flags over the ranks (one max, in
    // swap_values_and_measure_change): every rank sees the same SweepChange.
    const SweepChange change = kernel_sweep(evaluate);
    chooser.record(threads, std::chrono::duration<double>(Clock::now() - sweep_start).count());
    return change;
  }

  // With settings.progress, a line on stderr at most once a second after a phase's first 2 s.
  void report(const char* what, std::int64_t sweeps, double residual, Clock::time_point phase_start,
              Clock::time_point& last_report) const {
    if (!settings.progress) return;
    const auto now = Clock::now();
    if (now - phase_start > std::chrono::seconds(2) && now - last_report > std::chrono::seconds(1)) {
      std::fprintf(stderr, "mlsr: %s sweep %lld, residual %.3g, %.1f s\n", what, static_cast<long long>(sweeps),
                   residual, std::chrono::duration<double>(now - start).count());
      last_report = now;
    }
  }

  // The certified state (values and choices) kept while a candidate is checked.
  void save() {
    w.saved_V = w.V;  // same sizes: no allocation after the first time
    w.saved_input = w.choice_input;
    w.saved_layer = w.choice_layer;
  }
  void restore() {
    w.V = w.saved_V;
    w.choice_input = w.saved_input;
    w.choice_layer = w.saved_layer;
  }
  // The convergence rate for the upper candidate: the largest of the last `recent` ratios of
  // two consecutive monotone sweeps' changes (an estimate of the slowest mode's rate).
  double rate_estimate() const {
    double r = 0.0;
    for (int k = 0; k < std::min(ratio_count, recent); ++k) r = std::max(r, ratios[k]);
    return r;
  }

  // Policy steps (docs/solver.md). At a certified point V with choices μ (greedy for the
  // values before the last sweep), the policy's linear evaluation with the selectors of V
  // fixed: x = A x + b, (A x)(s) = Σ_x̂' P(x̂'|x̂, û_s)·x(sel(x̂', j_s, q_s)) and
  // b(s) = Σ P·[sel is the constant 1] − c(s) − κ, both 0 at the frozen slots. Restarted
  // GMRES (synth/dp/gmres.hpp) solves it from x = V, each product one policy-only sweep
  // (counted); the candidate min(1, max(0, x)) replaces V, and the next full sweep is its
  // check (kept if monotone, else the saved certified state comes back). Sums go per
  // axis-0 row, rows ascending (sum_rows when distributed), so that every decision is
  // the same for every thread and process count.
  //
  // y ← the linear part applied to x (affine: with b), by one policy-only sweep.
  void linear_sweep(const std::vector<double>& x, std::vector<double>& y, bool affine) {
    w.linear = true;
    w.affine = affine;
    w.margin = step_margin;
    fill_selected(w, x);
    sweep(true);  // V_next ← the linear part; then V ↔ V_next
    std::swap(y, w.V);
    w.linear = w.affine = false;
  }

  // The GMRES operator of policy steps: products, residuals, row-ordered dot products and
  // sup norms over the workspace slots (reduced over the ranks).
  void set_up_linear_operator() {
    // Passes over the vectors are short next to a sweep: threaded only from 64 × the sweep's threshold.
    op.min_parallel = 64 * w.min_parallel_cells * w.L * w.A;
    op.apply = [this](const std::vector<double>& v, std::vector<double>& y) { linear_sweep(v, y, false); };
    op.residual = [this](const std::vector<double>& x, std::vector<double>& r) {
      w.unit = unit_rhs;
      linear_sweep(x, r, !unit_rhs);
      w.unit = false;
      const auto n = static_cast<std::int64_t>(r.size());
#pragma omp parallel for schedule(static) if (n >= op.min_parallel)
      for (std::int64_t k = 0; k < n; ++k) r[static_cast<size_t>(k)] -= x[static_cast<size_t>(k)];
    };
    op.dots = [this](const std::vector<double>* const* vectors, int count, const std::vector<double>& v,
                     double* out) { row_ordered_dots(vectors, count, v, out); };
    op.sup_norm = [this](const std::vector<double>& v) {
      double m = 0.0;
      const auto n = static_cast<std::int64_t>(v.size());
#pragma omp parallel for reduction(max : m) schedule(static) if (n >= op.min_parallel)
      for (std::int64_t k = 0; k < n; ++k) m = std::max(m, std::abs(v[static_cast<size_t>(k)]));
      global_max(w, &m, 1);
      return m;
    };
  }

  // out[i] = vectors[i] · v, summed per axis-0 row and then over the rows in ascending order.
  void row_ordered_dots(const std::vector<double>* const* vectors, int count, const std::vector<double>& v,
                        double* out) {
    if (row_partials.size() < static_cast<size_t>(rows * count)) row_partials.resize(static_cast<size_t>(rows * count));
    const std::int64_t per_row = row_cells * w.L * w.A;
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
    for (std::int64_t row = 0; row < rows; ++row) {
      for (int i = 0; i < count; ++i) {
        const std::vector<double>& a = *vectors[i];
        double sum = 0.0;
        for (std::int64_t k = row * per_row; k < (row + 1) * per_row; ++k) sum += a[static_cast<size_t>(k)] * v[static_cast<size_t>(k)];
        row_partials[static_cast<size_t>(row * count + i)] = sum;
      }
    }
    if (comm) {
      comm->sum_rows(row_partials.data(), rows, count, out);
      return;
    }
    for (int i = 0; i < count; ++i) out[i] = 0.0;
    for (std::int64_t row = 0; row < rows; ++row)
      for (int i = 0; i < count; ++i) out[i] += row_partials[static_cast<size_t>(row * count + i)];
  }

  // Fixes the selectors of V and the inputs the current choices use (the same on every rank).
  void linearise_at_V() {
    build_selectors(w, dfa, successors);
    std::fill(w.input_used.begin(), w.input_used.end(), std::uint8_t{0});
    for (size_t k = 0; k < w.present.size(); ++k)
      if (w.present[k] && w.choice_input[k] >= 0) w.input_used[static_cast<size_t>(w.choice_input[k])] = 1;
    if (w.communication) {  // input_used decides which inputs a sweep visits: the same on every rank
      std::vector<double> used(w.input_used.begin(), w.input_used.end());
      global_max(w, used.data(), w.M);
      for (int u = 0; u < w.M; ++u) w.input_used[static_cast<size_t>(u)] = used[static_cast<size_t>(u)] > 0.0 ? 1 : 0;
    }
  }

  // Replaces V by a candidate (the caller saved the certified state); false when the budget
  // left no room for it (V is then the saved state again).
  bool policy_step(double last_change) {
    step_taken_at = last_change;
    const std::int64_t budget = std::min(settings.policy_max_sweeps, settings.max_iterations - result.iterations - 1);
    if (budget < 2) return false;
    linearise_at_V();
    candidate = w.V;
    GmresSettings gs;
    gs.restart = settings.policy_restart;
    gs.max_products = budget;
    // Early steps need not be exact (an inexact Newton step): the margin, and with it the
    // residual the solve must reach, is a fraction of the last sweep's change.
    // Once that fraction is below the tolerance the step is solved to κ: a check sweep can then
    // only stop the iteration (change < tolerance) after a step solved to κ, whose bias
    // (≈ κ × the expected number of steps) is negligible.
    const double inexact = settings.policy_forcing * last_change;
    step_margin = kappa < 0.0 || inexact < settings.tolerance ? kappa : std::max(kappa, inexact);
    gs.target = 0.5 * std::abs(step_margin);
    const GmresResult solved = gmres.solve(op, gs, candidate);
    result.iterations += solved.products;
    result.policy_sweeps += solved.products;
    const auto n = static_cast<std::int64_t>(candidate.size());
#pragma omp parallel for schedule(static) if (n >= op.min_parallel)
    for (std::int64_t k = 0; k < n; ++k)
      w.V[static_cast<size_t>(k)] = w.present[static_cast<size_t>(k)] ? std::clamp(candidate[static_cast<size_t>(k)], 0.0, 1.0) : 0.0;
    std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
    return true;
  }

  // settings.stop_values: every present slot within settings.stop_margin of its target (reduced
  // over the threads and ranks as a maximum, so the same on every count).
  bool reached_stop_values() {
    if (!settings.stop_values) return false;
    double short_of = 0.0;
    const auto n = static_cast<std::int64_t>(w.V.size());
#pragma omp parallel for reduction(max : short_of) schedule(static) if (w.N >= w.min_parallel_cells)
    for (std::int64_t k = 0; k < n; ++k)
      if (w.present[static_cast<size_t>(k)]) short_of = std::max(short_of, stop_target[static_cast<size_t>(k)] - w.V[static_cast<size_t>(k)]);
    global_max(w, &short_of, 1);
    return short_of <= settings.stop_margin;
  }

  // The largest present value (reduced over the threads and ranks).
  double largest_value() {
    double largest = 0.0;
    const auto n = static_cast<std::int64_t>(w.V.size());
#pragma omp parallel for reduction(max : largest) schedule(static) if (w.N >= w.min_parallel_cells)
    for (std::int64_t k = 0; k < n; ++k)
      if (w.present[static_cast<size_t>(k)]) largest = std::max(largest, w.V[static_cast<size_t>(k)]);
    global_max(w, &largest, 1);
    return largest;
  }

  // settings.undecided with tail_margin > 0: after k sweeps the undecided probability u_k has
  // u_H ≤ u_k · ρ^(⌊H/k⌋−1) with ρ = max u_k (H = tail_horizon; synth/dp/horizon_bound.hpp), so
  // the iteration may stop once ρ^⌊H/k⌋ ≤ tail_margin.
  bool reached_tail_margin() {
    if (!w.undecided || !(settings.tail_margin > 0.0)) return false;
    const double rho = largest_value();
    return std::pow(rho, static_cast<double>(settings.tail_horizon / std::max<std::int64_t>(result.iterations, 1))) <=
           settings.tail_margin;
  }

  // Phase 1: value iteration from V ≡ 0 with extrapolation and policy steps that are kept
  // only when the next sweep is monotone. Returns `certified`: the current values and choices
  // came out of a monotone sweep (V ≤ T̃^μ(V) up to the certificate of docs/solver.md).
  bool value_iteration() {
    const auto phase_start = Clock::now();
    auto last_report = phase_start;
    IterationState s;
    s.theta = settings.extrapolation_damping;
    while (result.iterations < settings.max_iterations) {
      const SweepChange change = sweep(false);
      ++result.iterations;
      report("value iteration", result.iterations, change.change, phase_start, last_report);
      if (s.policy_wait > 0) --s.policy_wait;
      if (!settle_pending_check(s, change)) continue;
      s.certified = change.monotone;
      result.residual = change.change;
      if (change.change < settings.tolerance || reached_tail_margin() || (s.certified && reached_stop_values())) {
        result.converged = true;
        break;
      }
      const double ratio = s.previous_change > 0.0 ? change.change / s.previous_change : -1.0;
      if (s.certified && ratio > 0.0) ratios[ratio_count++ % recent] = ratio;
      s.previous_change = change.change;
      if (try_policy_step(s, change)) continue;
      if (settings.extrapolate && s.certified && s.plain >= 2 && ratio > 0.0 && ratio < 1.0 && s.previous_ratio > 0.0 &&
          std::abs(ratio - s.previous_ratio) <= settings.extrapolation_ratio_spread * (1.0 - ratio) &&
          result.iterations < settings.max_iterations) {
        save();
        extrapolate(w, ratio, s.theta);
        s.checking = Pending::extrapolation;
      }
      s.previous_ratio = ratio;
    }
    // A step is only taken with a sweep left for its check (the condition above), so this
    // guard does not fire today; it keeps the invariant local.
    if (s.checking != Pending::none) restore();
    if (settings.progress && result.policy_steps_accepted + result.policy_steps_rejected > 0)
      std::fprintf(stderr, "mlsr: policy steps: %lld kept, %lld refused, %lld of the %lld sweeps\n",
                   static_cast<long long>(result.policy_steps_accepted), static_cast<long long>(result.policy_steps_rejected),
                   static_cast<long long>(result.policy_sweeps), static_cast<long long>(result.iterations));
    return s.certified;
  }

  // The sweep `change` just made decides the pending extrapolation or policy step (kept when
  // it was monotone, else the certified state is restored); without one it is a plain sweep.
  // False when a candidate was refused (the iteration goes on from the restored state).
  bool settle_pending_check(IterationState& s, const SweepChange& change) {
    if (s.checking == Pending::extrapolation) {
      s.checking = Pending::none;
      s.plain = 0;
      s.previous_change = s.previous_ratio = -1.0;
      if (!change.monotone) {
        // T̃(V_ext) fell below V_ext somewhere: V_ext is not certified; back to the
        // last certified values, with a smaller step next time.
        ++result.extrapolations_rejected;
        s.run_count = 0;
        restore();
        s.theta *= 0.5;
        return false;
      }
      ++result.extrapolations_accepted;
      s.run_count = 0;
      s.theta = std::min(settings.extrapolation_damping, 2.0 * s.theta);
    } else if (s.checking == Pending::policy) {
      s.checking = Pending::none;
      s.plain = 0;
      s.previous_change = s.previous_ratio = -1.0;
      if (!change.monotone) {
        // The candidate is not below T̃ of itself somewhere (a selector flipped, the solve
        // was not accurate enough, or the margin was too small): back to the certified state,
        // and more value iteration before the next try.
        ++result.policy_steps_rejected;
        s.run_count = 0;
        restore();
        s.policy_wait = s.policy_backoff;
        s.policy_backoff *= 2;
        return false;
      }
      ++result.policy_steps_accepted;
      s.run_count = 0;
      ended_by_policy_step = true;
    } else {
      ++s.plain;
      ended_by_policy_step = false;
      if (change.monotone) {
        s.run[s.run_count % IterationState::run_window] = change.change;
        ++s.run_count;
      } else {
        s.run_count = 0;
      }
    }
    return true;
  }

  // A policy step costs tens of sweeps (and a longer interval check): it is taken when value
  // iteration would still need more than policy_min_remaining sweeps at the recent rate ρ
  // of the last plain sweeps (log(τ/change)/log ρ), and again right after a kept one.
  // True when a step replaced V (its check is pending).
  bool try_policy_step(IterationState& s, const SweepChange& change) {
    constexpr int run_window = IterationState::run_window;
    bool slow = false;
    if (s.run_count >= run_window) {
      const double first = s.run[(s.run_count - run_window) % run_window], last = s.run[(s.run_count - 1) % run_window];
      const double rho = first > 0.0 ? std::pow(last / first, 1.0 / (run_window - 1)) : 0.0;
      slow = rho >= 1.0 || (rho > 0.0 && std::log(settings.tolerance / last) / std::log(rho) >
                                             static_cast<double>(settings.policy_min_remaining));
    }
    if (policy_steps && s.certified && s.policy_wait == 0 && change.change < settings.policy_start &&
        (ended_by_policy_step || slow) &&
        result.iterations + 2 < settings.max_iterations) {
      save();
      if (policy_step(change.change)) {
        s.checking = Pending::policy;
        s.previous_ratio = -1.0;
        return true;
      }
      restore();
    }
    return false;
  }

  // The upper bound (interval check, docs/solver.md). A start U_0 above the certified
  // values V is built from the convergence so far: with d the last sweep's change and ρ the
  // largest recent ratio of sweep changes, the geometric tail is V* − V ≈ d·ρ/(1 − ρ), so
  //   U_0 = min(1, V + 4·d⁺/(1 − ρ) + τ·(1 + depth(q)))   (τ the tolerance),
  // the depth term for the slots that have converged exactly (d = 0, e.g. bounded
  // specifications), where the rounding margin of T̂ must be absorbed by a margin that
  // decreases along the DFA's components. Then U_{r+1} = T̂U_r (the upper operator), each
  // sweep also being a check: if no slot increased (T̂U_r ≤ U_r), U′ = T̂U_r satisfies
  // T̂U′ ≤ U′ (monotonicity), hence T_δU′ ≤ U′, so U′ ≥ the least fixed point of T_δ
  // (Knaster–Tarski); U′ is reported. The sweeps smooth U_0's local defects (where d is
  // not yet proportional to the slowest mode) until the check passes, up to `upper_rounds`
  // sweeps; without a passing check no upper bound is reported. After a policy step the
  // start adds the step's move (below), and if that start does not pass, a second start adds
  // the expected number of steps φ of the last linearisation. The lower values and the
  // policy are restored afterwards.
  //
  // From U_0 = min(1, V + margin) (V the saved certified values), sweeps of T̂ until one
  // increases no slot, at most `rounds`; U′ and the gap are stored when one passes.
  void upper_sweeps_from(const std::vector<double>& margin, int rounds) {
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
    for (size_t k = 0; k < w.V.size(); ++k) w.V[k] = std::min(1.0, w.saved_V[k] + margin[k]);
    w.upper = true;
    for (int round = 0; round < rounds && !result.upper_certified; ++round) {
      const SweepChange change = sweep(false);
      ++result.upper_iterations;
      result.upper_certified = change.antitone;
    }
    w.upper = false;
  }

  void upper_check() {
    // U_0 = min(1, V + c·d⁺ + τ·(1 + depth)), d the last phase-1 change; U_{r+1} = T̂U_r.
    std::vector<double>& margin = result.upper_value;  // a buffer until U′ is stored
    margin.assign(w.V.size(), 0.0);
    if (ended_by_policy_step) {
      // After a policy step the last change is tiny and has no shape, but the step's own move
      // Δ = V − V_before (V_before: the certified state saved before the step) has the shape of
      // the error it removed. The steps converge about linearly, by q = (the check's change) /
      // (the change when the step was taken) per step, so V* − V ≈ q·Δ: the first start adds
      // 16·q·Δ⁺, at no sweep's cost.
      const double scale = step_taken_at > 0.0 ? upper_step_safety * result.residual / step_taken_at : 0.0;
      for (size_t k = 0; k < w.V.size(); ++k)
        if (w.present[k]) margin[k] = scale * std::max(w.V[k] - w.saved_V[k], 0.0);
    }
    save();
    const double c = 4.0 / (1.0 - std::clamp(rate_estimate(), 0.0, 0.9999));
    const std::vector<int> depth = component_depths(dfa, w.active_states, w.active_index);
    for (size_t k = 0; k < w.V.size(); ++k)
      if (w.present[k])
        margin[k] += c * std::max(w.difference[k], 0.0) + settings.tolerance * (1.0 + depth[k % static_cast<size_t>(w.A)]);
    upper_sweeps_from(margin, settings.upper_rounds);
    if (!result.upper_certified && ended_by_policy_step) upper_sweeps_from_expected_steps(margin);
    result.upper_value.clear();
    if (result.upper_certified) {
      double gap = 0.0;
      for (size_t k = 0; k < w.V.size(); ++k)
        if (w.present[k]) gap = std::max(gap, w.V[k] - w.saved_V[k]);
      global_max(w, &gap, 1);
      result.gap = gap;
      result.upper_value = w.V;  // U′ by workspace slot until the result is written
    }
    restore();
    std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
  }

  // Where the step's move does not have the error's shape (a slot the step left alone but
  // below the fixed point), the second start adds η·φ, φ ≈ the expected number of steps of
  // the policy (φ = Aφ + 1 of the last linearisation, solved roughly): then
  // T̂(V + ηφ) ≈ V + (T̃V − V) + η(φ − 1) + slack stays below V + ηφ wherever the policy's
  // choice is the maximiser; the sweeps smooth the rest. Linearised at the certified
  // values and choices (the first start's sweeps replaced both).
  void upper_sweeps_from_expected_steps(std::vector<double>& margin) {
    restore();
    linearise_at_V();
    std::fill(candidate.begin(), candidate.end(), 0.0);
    unit_rhs = true;
    GmresSettings gs;
    gs.restart = settings.policy_restart;
    gs.max_products = settings.upper_rounds;
    gs.target = 0.25;
    result.upper_iterations += gmres.solve(op, gs, candidate).products;
    unit_rhs = false;
    const double eta = 4.0 * result.residual;
    for (size_t k = 0; k < w.V.size(); ++k)
      if (w.present[k]) margin[k] += eta * std::max(candidate[k], 0.0);
    upper_sweeps_from(margin, settings.upper_rounds);
  }

  // Fallback phase 2 (not reached when phase 1 ends with a monotone sweep): evaluation
  // of the stored stationary policy alone from V ≡ 0, monotone from below.
  void policy_evaluation() {
    std::fill(w.V.begin(), w.V.end(), 0.0);
    std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
    const auto phase_start = Clock::now();
    auto last_report = phase_start;
    while (result.evaluation_iterations < settings.max_iterations) {
      const SweepChange change = sweep(true);
      ++result.evaluation_iterations;
      result.evaluation_residual = change.change;
      report("policy evaluation", result.evaluation_iterations, change.change, phase_start, last_report);
      if (change.change < settings.tolerance) {
        result.evaluation_converged = true;
        break;
      }
    }
  }

  // A fixed policy's start (evaluate_robust_policy) certifies the sweeps after it only if it lies
  // below T̃^μ of itself: a check sweep from it; where a slot decreased, the start there is lowered
  // to the sweep's value (rounds 1–8) or to 0 (later rounds: a zero satisfies the check, and the
  // lowering spreads to the slots that lean on it), and the check repeats; after 64 rounds the
  // start is V ≡ 0, which always passes. The passing check is an ordinary monotone sweep.
  void certify_start() {
    std::vector<double> lowered = w.V;
    for (int round = 0; result.iterations < settings.max_iterations; ++round) {
      if (round == 64) std::fill(lowered.begin(), lowered.end(), 0.0);
      w.V = lowered;
      const SweepChange change = sweep(false);
      ++result.iterations;
      if (change.monotone) return;
      for (size_t k = 0; k < lowered.size(); ++k)
        if (w.present[k] && w.difference[k] < 0.0) lowered[k] = round < 8 ? w.V[k] : 0.0;
    }
    std::fill(w.V.begin(), w.V.end(), 0.0);  // no sweep left: 0, below T̃^μ(0)
  }

  // The result by (layer, DFA state, cell): 1 at accepting states, the workspace's values and
  // choices at present slots, 0 and −1 elsewhere; U′ the same way when it was certified.
  void write_result() {
    const auto total = static_cast<size_t>(w.L) * static_cast<size_t>(w.Q) * static_cast<size_t>(w.N);
    result.value.assign(total, 0.0);
    result.input.assign(total, -1);
    result.next_layer.assign(total, -1);
    std::vector<double> upper_slots;  // U′ by workspace slot
    if (result.upper_certified) {
      upper_slots.swap(result.upper_value);
      result.upper_value.assign(total, 0.0);
    }
    for (int i = 0; i < w.L; ++i) {
      for (int q = 0; q < w.Q; ++q) {
        const int a = w.active_index[static_cast<size_t>(q)];
        for (std::int64_t cell = 0; cell < w.N; ++cell) {
          const auto out = static_cast<size_t>(result.index(i, q, cell));
          if (dfa.accepting[static_cast<size_t>(q)]) {
            result.value[out] = 1.0;
            if (result.upper_certified) result.upper_value[out] = 1.0;
          } else if (a >= 0 && w.present[static_cast<size_t>(w.at(cell, i, a))]) {
            const auto slot = static_cast<size_t>(w.at(cell, i, a));
            result.value[out] = w.V[slot];
            result.input[out] = w.choice_input[slot];
            result.next_layer[out] = w.choice_layer[slot];
            if (result.upper_certified) result.upper_value[out] = upper_slots[slot];
          }
        }
      }
    }
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  }

  // The inputs of the run.
  const Kernel& kernel;
  std::int64_t num_cells;
  int num_inputs;
  const Dfa& dfa;
  const std::vector<EpsilonSuccessors>& successors;
  const Eigen::MatrixXd& delta;
  const LayerStructure& layers;
  const RobustDpSettings& settings;
  const FixedPolicy* fixed;
  Clock::time_point start;

  Workspace w;
  std::vector<double> stop_target;  // settings.stop_values by workspace slot
  FastBuffers buffers;
  RobustDpResult result;
  const DpCommunication* comm = nullptr;
  std::int64_t row_cells = 1;
  bool policy_steps = false;  // policy steps can run on this problem (policy_steps_can_run and the rows)

  // The chosen count stays in force between sweeps too (extrapolation, checks, policy steps,
  // the interval check): on a busy machine each region run with the full team can wait a
  // scheduler time slice for its descheduled thread. Restored when the DP returns or throws.
  struct RestoreThreads {
    int count;
    ~RestoreThreads() { omp_set_num_threads(count); }
  };
  int most_threads = omp_get_max_threads();
  ThreadChooser chooser{1};
  RestoreThreads restore_threads{most_threads};
  int current_threads = most_threads;

  static constexpr int recent = 8;  // rate_estimate's window
  double ratios[recent] = {};
  int ratio_count = 0;

  // Policy steps and the second start of the interval check.
  Gmres gmres;
  GmresOperator op;
  std::vector<double> row_partials;
  std::int64_t rows = 0;    // axis-0 rows of row_cells cells (policy steps only)
  double kappa = 0.0;       // the policy-evaluation margin κ
  double step_margin = 0.0;  // κ of the current step
  bool unit_rhs = false;    // the residual of φ = Aφ + 1 instead of x = A x + b
  std::vector<double> candidate;
  double step_taken_at = 0.0;  // the last sweep's change when the latest policy step was taken
  bool ended_by_policy_step = false;  // the last phase-1 sweep was the check of a policy step
};

template <class Kernel>
RobustDpResult run_dp(const Kernel& kernel, std::int64_t num_cells, int num_inputs, const Dfa& dfa,
                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                      const LayerStructure& layers, const RobustDpSettings& settings,
                      const FixedPolicy* fixed = nullptr) {
  DpRun<Kernel> run(kernel, num_cells, num_inputs, dfa, successors, delta, layers, settings, fixed);
  return run.run();
}

}  // namespace

RobustDpResult robust_dynamic_program(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(ExactKernel{abstraction, settings.gauss_seidel}, abstraction.num_cells(), abstraction.num_inputs(),
                dfa, successors, delta, layers, settings);
}

RobustDpResult robust_dynamic_program(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings);
}

RobustDpResult robust_dynamic_program(const BlockAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings);
}

RobustDpResult robust_dynamic_program(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  return run_dp(abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings);
}

RobustDpResult evaluate_robust_policy(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(ExactKernel{abstraction, settings.gauss_seidel}, abstraction.num_cells(), abstraction.num_inputs(),
                dfa, successors, delta, layers, settings, &policy);
}

RobustDpResult evaluate_robust_policy(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings, &policy);
}

RobustDpResult evaluate_robust_policy(const BlockAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings, &policy);
}

RobustDpResult evaluate_robust_policy(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy) {
  return run_dp(abstraction, abstraction.num_cells, abstraction.num_inputs(), dfa, successors, delta, layers,
                settings, &policy);
}

}  // namespace mlsr
