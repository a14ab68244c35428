#include "synth/robust_dp.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "common/error.hpp"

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
  std::vector<double> W;           // N × L × A: min over Q⁺ of v
  std::vector<std::int32_t> choice_input, choice_layer;  // N × L × A
  std::vector<std::uint8_t> present;                     // N × L × A
  std::vector<std::uint8_t> cell_any;                    // N: some layer exists here
  std::int64_t min_parallel_cells = 0;

  std::int64_t at(std::int64_t cell, int layer, int a) const {
    return (cell * L + layer) * A + a;
  }
};

// W(x̂', j, q) = min over q' ∈ Q⁺_εj(q, x̂') of v(x̂', q', j).
void build_successor_minimum(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors) {
#pragma omp parallel for schedule(static) if (w.N >= w.min_parallel_cells)
  for (std::int64_t cell = 0; cell < w.N; ++cell) {
    for (int j = 0; j < w.L; ++j) {
      const EpsilonSuccessors& succ = successors[static_cast<size_t>(j)];
      for (int a = 0; a < w.A; ++a) {
        const auto successors_here = succ.at(cell, w.active_states[static_cast<size_t>(a)]);
        // An empty Q⁺ would make the minimum vacuous (1); count it as failure.
        double minimum = successors_here.empty() ? 0.0 : 1.0;
        for (std::int32_t next : successors_here) {
          double v;
          if (dfa.accepting[static_cast<size_t>(next)]) {
            v = 1.0;
          } else if (dfa.sink[static_cast<size_t>(next)]) {
            v = 0.0;
          } else {
            // V(x̂', q', ≤j): the best layer k ≤ j that exists at (x̂', q').
            const int b = w.active_index[static_cast<size_t>(next)];
            v = 0.0;
            for (int k = 0; k <= j; ++k)
              if (w.present[static_cast<size_t>(w.at(cell, k, b))]) v = std::max(v, w.V[static_cast<size_t>(w.at(cell, k, b))]);
          }
          minimum = std::min(minimum, v);
        }
        w.W[static_cast<size_t>(w.at(cell, j, a))] = minimum;
      }
    }
  }
}

// One sweep V_next = T(V) (phase 1, `evaluate` false: optimise and update the
// choices) or V_next = T^μ(V) for the stored choices (phase 2). Returns the
// sup-norm change.
double sweep(Workspace& w, const Abstraction& abs, const Eigen::MatrixXd& delta, const LayerStructure& layers,
             bool evaluate) {
  const int LA = w.L * w.A;
  double change = 0.0;
#pragma omp parallel reduction(max : change) if (w.N >= w.min_parallel_cells)
  {
    std::vector<double> acc(static_cast<size_t>(LA));
    std::vector<double> best(static_cast<size_t>(LA));
#pragma omp for schedule(dynamic, 64)
    for (std::int64_t cell = 0; cell < w.N; ++cell) {
      const std::int64_t base = w.at(cell, 0, 0);
      if (!w.cell_any[static_cast<size_t>(cell)]) continue;
      if (!evaluate) {
        // A kept choice is the incumbent: a new candidate must beat it strictly.
        std::fill(best.begin(), best.end(), -1.0);
      }
      for (int u = 0; u < w.M; ++u) {
        if (evaluate) {
          bool used = false;
          for (int k = 0; k < LA && !used; ++k)
            used = w.present[static_cast<size_t>(base + k)] && w.choice_input[static_cast<size_t>(base + k)] == u;
          if (!used) continue;
        }
        const TransitionMatrix& P = abs.transitions[static_cast<size_t>(u)];
        const std::int32_t begin = P.outerIndexPtr()[cell], end = P.outerIndexPtr()[cell + 1];
        std::fill(acc.begin(), acc.end(), 0.0);
        const std::int32_t* cols = P.innerIndexPtr();
        const double* probs = P.valuePtr();
        for (std::int32_t e = begin; e < end; ++e) {
          const double p = probs[e];
          const double* wrow = &w.W[static_cast<size_t>(static_cast<std::int64_t>(cols[e]) * LA)];
          for (int k = 0; k < LA; ++k) acc[static_cast<size_t>(k)] += p * wrow[k];
        }
        const double slack = probability_rounding_slack(end - begin, abs.state_dim);
        for (int i = 0; i < w.L; ++i) {
          for (int a = 0; a < w.A; ++a) {
            const auto slot = static_cast<size_t>(base + i * w.A + a);
            if (!w.present[slot]) continue;
            auto candidate = [&](int j) {
              return std::clamp(acc[static_cast<size_t>(j * w.A + a)] - delta(i, j) - slack, 0.0, 1.0);
            };
            if (evaluate) {
              if (w.choice_input[slot] == u) w.V_next[slot] = candidate(w.choice_layer[slot]);
              continue;
            }
            auto consider = [&](int j) {
              const double c = candidate(j);
              const bool incumbent = w.choice_input[slot] == u && w.choice_layer[slot] == j;
              const size_t b = static_cast<size_t>(i * w.A + a);
              // The previous choice wins ties; otherwise the first (lowest
              // index) strictly better candidate does.
              if (c > best[b] || (incumbent && c == best[b])) {
                best[b] = c;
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
      for (int k = 0; k < LA; ++k) {
        const auto slot = static_cast<size_t>(base + k);
        change = std::max(change, std::abs(w.V_next[slot] - w.V[slot]));
      }
    }
  }
  std::swap(w.V, w.V_next);
  return change;
}

}  // namespace

RobustDpResult robust_dynamic_program(const Abstraction& abs, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings) {
  const auto start = Clock::now();
  Workspace w;
  w.L = layers.num_layers;
  w.Q = dfa.num_states;
  w.N = abs.num_cells();
  w.M = abs.num_inputs();
  w.min_parallel_cells = settings.min_parallel_cells;
  ensure(static_cast<int>(successors.size()) == w.L, "one Q⁺ table per layer");
  ensure(delta.rows() == w.L && delta.cols() == w.L, "δ is L × L");
  w.active_index.assign(static_cast<size_t>(w.Q), -1);
  for (int q = 0; q < w.Q; ++q) {
    if (dfa.is_active(q)) {
      w.active_index[static_cast<size_t>(q)] = static_cast<int>(w.active_states.size());
      w.active_states.push_back(q);
    }
  }
  w.A = static_cast<int>(w.active_states.size());
  const auto size = static_cast<size_t>(w.N * w.L * w.A);
  w.V.assign(size, 0.0);
  w.V_next.assign(size, 0.0);
  w.W.assign(size, 0.0);
  w.choice_input.assign(size, -1);
  w.choice_layer.assign(size, -1);
  w.present.assign(size, 0);
  w.cell_any.assign(static_cast<size_t>(w.N), 0);
  for (std::int64_t cell = 0; cell < w.N; ++cell)
    for (int i = 0; i < w.L; ++i)
      for (int a = 0; a < w.A; ++a)
        if (layers.present(i, cell, w.active_states[static_cast<size_t>(a)])) {
          w.present[static_cast<size_t>(w.at(cell, i, a))] = 1;
          w.cell_any[static_cast<size_t>(cell)] = 1;
        }

  RobustDpResult result;
  result.num_layers = w.L;
  result.num_states = w.Q;
  result.num_cells = w.N;

  auto run_phase = [&](bool evaluate, std::int64_t& iterations, bool& converged, double& residual) {
    std::fill(w.V.begin(), w.V.end(), 0.0);
    std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
    const auto phase_start = Clock::now();
    auto last_report = phase_start;
    iterations = 0;
    converged = false;
    residual = 0.0;
    while (iterations < settings.max_iterations) {
      build_successor_minimum(w, dfa, successors);
      residual = sweep(w, abs, delta, layers, evaluate);
      ++iterations;
      if (settings.progress) {
        const auto now = Clock::now();
        if (now - phase_start > std::chrono::seconds(2) && now - last_report > std::chrono::seconds(1)) {
          std::fprintf(stderr, "mlsr: %s sweep %lld, residual %.3g, %.1f s\n",
                       evaluate ? "policy evaluation" : "value iteration", static_cast<long long>(iterations),
                       residual, std::chrono::duration<double>(now - start).count());
          last_report = now;
        }
      }
      if (residual < settings.tolerance) {
        converged = true;
        break;
      }
    }
  };
  if (w.A > 0) {
    run_phase(false, result.iterations, result.converged, result.residual);
    run_phase(true, result.evaluation_iterations, result.evaluation_converged, result.evaluation_residual);
  } else {
    result.converged = result.evaluation_converged = true;
  }

  const auto total = static_cast<size_t>(w.L) * static_cast<size_t>(w.Q) * static_cast<size_t>(w.N);
  result.value.assign(total, 0.0);
  result.input.assign(total, -1);
  result.next_layer.assign(total, -1);
  for (int i = 0; i < w.L; ++i) {
    for (int q = 0; q < w.Q; ++q) {
      const int a = w.active_index[static_cast<size_t>(q)];
      for (std::int64_t cell = 0; cell < w.N; ++cell) {
        const auto out = static_cast<size_t>(result.index(i, q, cell));
        if (dfa.accepting[static_cast<size_t>(q)]) {
          result.value[out] = 1.0;
        } else if (a >= 0 && w.present[static_cast<size_t>(w.at(cell, i, a))]) {
          const auto slot = static_cast<size_t>(w.at(cell, i, a));
          result.value[out] = w.V[slot];
          result.input[out] = w.choice_input[slot];
          result.next_layer[out] = w.choice_layer[slot];
        }
      }
    }
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace mlsr
