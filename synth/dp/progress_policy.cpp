#include "synth/dp/progress_policy.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <chrono>
#include <string>
#include <type_traits>
#include <variant>

#include "common/core/error.hpp"
#include "common/core/thread_count.hpp"
#include "synth/dp/slot_layout.hpp"
#include "synth/dp/thread_chooser.hpp"

namespace mlsr {
namespace {

constexpr double infinite_steps = std::numeric_limits<double>::infinity();

// E[x](x̂, û) for all cells and one input, K value vectors per cell (cell-major), from the
// abstraction the DP used. prepare() takes the values of a sweep (the snapped mode convolves
// them once), expectation() fills N × K.
struct ExactSource {
  const Abstraction& abs;
  int threads;  // the parallel regions' team (the sweep's chosen count)
  const double* x = nullptr;
  int K = 0;
  void prepare(const double* values, int k) { x = values, K = k; }
  void expectation(int u, double* out) const {
    const TransitionMatrix& P = abs.transitions[static_cast<size_t>(u)];
    const std::int64_t N = abs.num_cells();
#pragma omp parallel for schedule(static) num_threads(threads) if (N >= 512)
    for (std::int64_t cell = 0; cell < N; ++cell) {
      double* acc = out + cell * K;
      std::fill(acc, acc + K, 0.0);
      for (std::int32_t e = P.outerIndexPtr()[cell]; e < P.outerIndexPtr()[cell + 1]; ++e) {
        const double p = P.valuePtr()[e];
        const double* row = x + static_cast<std::int64_t>(P.innerIndexPtr()[e]) * K;
        for (int k = 0; k < K; ++k) acc[k] += p * row[k];
      }
    }
  }
};

// The separable and block modes share the contract of expectation(u, values, K, out, scratch)
// (common/abstraction/separable_abstraction.hpp, common/abstraction/block_abstraction.hpp).
template <class FastAbstraction>
struct FastSource {
  const FastAbstraction& abs;
  int threads;
  std::vector<double> scratch, buffer;  // the contraction's rows (≥ the grid's)
  const double* x = nullptr;
  int K = 0;
  void prepare(const double* values, int k) {
    x = values, K = k;
    scratch.resize(static_cast<size_t>(std::max(abs.num_cells, abs.workspace_cells) * K));
    buffer.resize(scratch.size());
  }
  void expectation(int u, double* out) {
    abs.expectation(u, x, K, buffer.data(), scratch.data(), threads);
    std::copy(buffer.begin(), buffer.begin() + abs.num_cells * K, out);
  }
};

struct SnappedSource {
  const SnappedAbstraction& abs;
  int threads;
  std::vector<double> G, scratch;
  int K = 0;
  void prepare(const double* values, int k) {
    K = k;
    G.resize(static_cast<size_t>(abs.workspace_cells * K));
    scratch.resize(G.size());
    abs.convolve(values, K, G.data(), scratch.data(), threads);
  }
  void expectation(int u, double* out) const {
    const std::int64_t N = abs.num_cells;
    const int M = abs.num_inputs();
#pragma omp parallel for schedule(static) num_threads(threads) if (N >= 512)
    for (std::int64_t cell = 0; cell < N; ++cell) {
      const std::int32_t t = abs.target[static_cast<size_t>(cell * M + u)];
      for (int k = 0; k < K; ++k) out[cell * K + k] = t < 0 ? 0.0 : G[static_cast<size_t>(static_cast<std::int64_t>(t) * K + k)];
    }
  }
};

// The successor aggregate per (cell, j, a) over Q⁺_εj(q_a, C x̂'): for the values (minimum of
// v_V, as the DP) or for the steps (maximum of h_S, divided by `scale` to lie in [0, 1]).
// Cells outside X, empty Q⁺: 0.
void successor_values(const SlotLayout& s, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors,
                      const std::vector<std::uint8_t>& inside, const std::vector<std::int8_t>& kstar,
                      const RobustDpResult* bound, const std::vector<double>* steps, double scale, std::vector<double>& X,
                      int threads, const EpsilonSuccessors* step_labels = nullptr) {
  X.assign(static_cast<size_t>(s.N * s.K()), 0.0);
#pragma omp parallel for schedule(static) num_threads(threads) if (s.N >= 512)
  for (std::int64_t cell = 0; cell < s.N; ++cell) {
    if (!inside[static_cast<size_t>(cell)]) continue;
    for (int j = 0; j < s.L; ++j)
      for (int a = 0; a < s.A; ++a) {
        const EpsilonSuccessors& labels = steps && step_labels ? *step_labels : successors[static_cast<size_t>(j)];
        const auto next_states = labels.at(cell, s.active_states[static_cast<size_t>(a)]);
        double aggregate = next_states.empty() || steps ? 0.0 : 1.0;
        for (std::int32_t next : next_states) {
          double v = 0.0;
          if (dfa.accepting[static_cast<size_t>(next)]) {
            v = steps ? 0.0 : 1.0;
          } else if (!dfa.sink[static_cast<size_t>(next)]) {
            // The controller's layer k* after the step (BestLayer by the bound's values): its
            // value V(x̂', q', ≤j) for the restriction, its steps for the steps' sweeps.
            const int b = s.active_index[static_cast<size_t>(next)];
            const int k = kstar[static_cast<size_t>(s.at(cell, j, b))];
            if (k >= 0)
              v = steps ? (*steps)[static_cast<size_t>(s.at(cell, k, b))] / scale
                        : bound->value[static_cast<size_t>(s.out_of(cell, k, b))];
          }
          aggregate = steps ? std::max(aggregate, v) : std::min(aggregate, v);
        }
        X[static_cast<size_t>(s.at(cell, j, a))] = aggregate;
      }
  }
}

// The restriction: bit u·L + j of a slot's mask is set when Q(s, (u, j)) ≥ V(s) − η.
struct Allowed {
  int words = 0;
  std::vector<std::uint64_t> mask;     // slots × words
  std::vector<std::uint8_t> input_any;  // M: some slot allows this input
  bool has(std::int64_t slot, int bit) const {
    return (mask[static_cast<size_t>(slot * words + bit / 64)] >> (bit % 64)) & 1u;
  }
};

template <class Source>
Allowed restrict_actions(const SlotLayout& s, Source& source, const std::vector<double>& W, const Eigen::MatrixXd& delta,
                         const LayerStructure& layers, const RobustDpResult& bound, double slack) {
  Allowed allowed;
  allowed.words = (s.M * s.L + 63) / 64;
  allowed.mask.assign(static_cast<size_t>(s.N * s.K() * allowed.words), 0);
  allowed.input_any.assign(static_cast<size_t>(s.M), 0);
  const int K = s.K();
  std::vector<double> E(static_cast<size_t>(s.N * K));
  source.prepare(W.data(), K);
  for (int u = 0; u < s.M; ++u) {
    source.expectation(u, E.data());
    std::uint8_t any = 0;
#pragma omp parallel for schedule(static) reduction(| : any) num_threads(source.threads) if (s.N >= 512)
    for (std::int64_t cell = 0; cell < s.N; ++cell)
      for (int i = 0; i < s.L; ++i)
        for (int a = 0; a < s.A; ++a) {
          const std::int64_t slot = s.at(cell, i, a);
          if (!s.present[static_cast<size_t>(slot)]) continue;
          const double threshold = bound.value[static_cast<size_t>(s.out_of(cell, i, a))] - slack;
          const SwitchTargets switching = switch_targets(layers, i, cell);
          for (int j = switching.first; j < switching.end; ++j) {
            const double q = std::clamp(E[static_cast<size_t>(cell * K + j * s.A + a)] - delta(i, j), 0.0, 1.0);
            if (q < threshold) continue;
            const int bit = u * s.L + j;
            allowed.mask[static_cast<size_t>(slot * allowed.words + bit / 64)] |= std::uint64_t{1} << (bit % 64);
            any = 1;
          }
        }
    allowed.input_any[static_cast<size_t>(u)] = any;
  }
  // μ0 always (V ≤ T^μ0 V up to the DP's rounding slack, which the threshold above does not subtract).
  for (std::int64_t cell = 0; cell < s.N; ++cell)
    for (int i = 0; i < s.L; ++i)
      for (int a = 0; a < s.A; ++a) {
        const std::int64_t slot = s.at(cell, i, a);
        const auto out = static_cast<size_t>(s.out_of(cell, i, a));
        if (!s.present[static_cast<size_t>(slot)] || bound.input[out] < 0) continue;
        const int bit = bound.input[out] * s.L + bound.next_layer[out];
        allowed.mask[static_cast<size_t>(slot * allowed.words + bit / 64)] |= std::uint64_t{1} << (bit % 64);
        allowed.input_any[static_cast<size_t>(bound.input[out])] = 1;
      }
  return allowed;
}

// The steps' iteration state: S, this sweep's minimum and argmin, μ0's own candidate.
struct StepsState {
  std::vector<double> S, next, mu0_value, change, previous_change;
  std::vector<std::int32_t> best_input, best_layer;
};

// One sweep S ← min over allowed (u, j) of 1 + E_u[G_S](j, a); returns the largest change.
template <class Source>
double steps_sweep(const SlotLayout& s, Source& source, const Allowed& allowed, const std::vector<double>& G, double scale,
                   const RobustDpResult& bound, StepsState& st, std::vector<double>& E) {
  const int K = s.K();
  std::fill(st.next.begin(), st.next.end(), infinite_steps);
  source.prepare(G.data(), K);
  for (int u = 0; u < s.M; ++u) {
    if (!allowed.input_any[static_cast<size_t>(u)]) continue;
    source.expectation(u, E.data());
#pragma omp parallel for schedule(static) num_threads(source.threads) if (s.N >= 512)
    for (std::int64_t cell = 0; cell < s.N; ++cell)
      for (int i = 0; i < s.L; ++i)
        for (int a = 0; a < s.A; ++a) {
          const std::int64_t slot = s.at(cell, i, a);
          if (!s.present[static_cast<size_t>(slot)]) continue;
          const auto out = static_cast<size_t>(s.out_of(cell, i, a));
          for (int j = 0; j < s.L; ++j) {
            if (!allowed.has(slot, u * s.L + j)) continue;
            const double c = 1.0 + scale * E[static_cast<size_t>(cell * K + j * s.A + a)];
            const auto k = static_cast<size_t>(slot);
            if (bound.input[out] == u && bound.next_layer[out] == j) st.mu0_value[k] = c;
            if (c < st.next[k]) {  // inputs and layers ascend: ties keep the lowest (u, j)
              st.next[k] = c;
              st.best_input[k] = u;
              st.best_layer[k] = j;
            }
          }
        }
  }
  // The change relative to max(1, S), over the slots below the cap (the cap stands for +inf).
  double change = 0.0;
  std::swap(st.change, st.previous_change);
  for (size_t k = 0; k < st.S.size(); ++k) {
    if (!s.present[k]) continue;
    st.next[k] = std::min(st.next[k], scale);
    st.change[k] = st.next[k] - st.S[k];
    if (st.next[k] < scale) change = std::max(change, std::abs(st.change[k]) / std::max(1.0, st.next[k]));
  }
  std::swap(st.S, st.next);
  return change;
}

// The geometric tail of the iteration, slot by slot as the DP's extrapolation (docs/solver.md):
// r = min(d_k / d_{k−1}, ρ), S += θ·r/(1 − r)·d_k, capped. The steps are estimates, so nothing
// checks the jump; the sweeps after it correct an overshoot (the iteration converges from any
// start where an allowed proper policy exists), and slots without one run into the cap.
void extrapolate_steps(const SlotLayout& s, StepsState& st, double rho, double cap) {
  for (size_t k = 0; k < st.S.size(); ++k) {
    const double d2 = st.change[k], d1 = st.previous_change[k];
    if (!s.present[k] || !(d2 > 0.0 && d1 > 0.0)) continue;
    const double r = std::min(d2 / d1, rho);
    st.S[k] = std::min(cap, st.S[k] + 0.9 * r / (1.0 - r) * d2);
  }
}

// A slot still growing at the rate of the sweep before (ratio ≥ 1 − 1e-4, after 64 sweeps)
// is taken as undecided: no allowed policy reaches a decision from there with probability 1.
inline bool diverging(const StepsState& st, size_t k, std::int64_t sweep, double tolerance) {
  return sweep >= 64 && st.change[k] >= tolerance * std::max(1.0, st.S[k]) && st.change[k] >= (1.0 - 1e-4) * st.previous_change[k];
}

// The steps sweeps' thread count, chosen per sweep by measurement as the DP's (a team of two
// on a busy machine spends most of a steps sweep at its barriers: syscore_carpark2d's 54 steps
// sweeps took 3.8 s with 2 threads and 0.57 s with 1 at load 9). The count goes to the
// source's parallel regions (num_threads); OpenMP's own count is never set.
class SweepThreads {
 public:
  SweepThreads(std::int64_t cells, int most) : chooser_(cells >= 512 ? most : 1) {}
  template <class Sweep>
  auto run(int& threads, Sweep&& sweep) {
    threads = chooser_.next();
    const auto start = std::chrono::steady_clock::now();
    auto result = sweep();
    chooser_.record(threads, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    return result;
  }

 private:
  ThreadChooser chooser_;
};

template <class Source>
ProgressChoice choose(const SlotLayout& s, Source& source, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors,
                      const Eigen::MatrixXd& delta, const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                      const RobustDpResult& bound, const ProgressSettings& settings) {
  ensure(static_cast<std::int64_t>(bound.value.size()) == s.N * s.L * s.Q, "the bound has L × Q × cells values");
  // k*: the controller's layer after a step, by the bound's values (as verify/refined_controller).
  const std::vector<std::int8_t> kstar = controller_layers(s, bound.value);
  std::vector<double> X;
  successor_values(s, dfa, successors, inside, kstar, &bound, nullptr, 1.0, X, source.threads);
  const Allowed allowed = restrict_actions(s, source, X, delta, layers, bound, settings.slack);
  ProgressChoice result;
  result.sweeps = 1;
  const auto slots = static_cast<size_t>(s.N * s.K());
  StepsState st;
  st.S.assign(slots, 0.0);
  st.next.assign(slots, 0.0);
  st.mu0_value.assign(slots, infinite_steps);
  st.change.assign(slots, 0.0);
  st.previous_change.assign(slots, 0.0);
  st.best_input.assign(slots, -1);
  st.best_layer.assign(slots, -1);
  std::vector<double> E(slots);
  // S ≤ the cap (+inf's stand-in): dividing by it keeps the aggregated values in [0, 1], the
  // abstractions' range.
  const double scale = settings.cap;
  std::int64_t sweep = 0;
  double previous = -1.0, previous_ratio = -1.0;
  SweepThreads threads(s.N, source.threads);
  while (sweep < settings.max_sweeps) {
    const double change = threads.run(source.threads, [&] {
      successor_values(s, dfa, successors, inside, kstar, nullptr, &st.S, scale, X, source.threads, settings.step_labels);
      return steps_sweep(s, source, allowed, X, scale, bound, st, E);
    });
    ++sweep;
    if (change < settings.tolerance) {
      result.converged = true;
      break;
    }
    bool all_settled = sweep >= 64;
    for (size_t k = 0; k < slots && all_settled; ++k)
      if (s.present[k] && st.S[k] < scale && std::abs(st.change[k]) >= settings.tolerance * std::max(1.0, st.S[k]) &&
          !diverging(st, k, sweep, settings.tolerance))
        all_settled = false;
    if (all_settled) break;
    const double ratio = previous > 0.0 ? change / previous : -1.0;
    if (ratio > 0.0 && ratio < 1.0 && previous_ratio > 0.0 && std::abs(ratio - previous_ratio) <= 0.05 * (1.0 - ratio)) {
      extrapolate_steps(s, st, ratio, scale);
      previous_ratio = -1.0;  // two plain sweeps before the next jump
      previous = -1.0;
      continue;
    }
    previous_ratio = ratio;
    previous = change;
  }
  result.sweeps += sweep;
  const auto total = static_cast<size_t>(s.N * s.L * s.Q);
  result.input = bound.input;
  result.next_layer = bound.next_layer;
  result.expected_steps.assign(total, 0.0);
  result.last_iterate.assign(total, 0.0);
  for (std::int64_t cell = 0; cell < s.N; ++cell)
    for (int i = 0; i < s.L; ++i)
      for (int a = 0; a < s.A; ++a) {
        const auto k = static_cast<size_t>(s.at(cell, i, a));
        if (!s.present[k]) continue;
        const auto out = static_cast<size_t>(s.out_of(cell, i, a));
        result.last_iterate[out] = st.S[k];
        for (int u = 0; u < s.M; ++u)
          for (int j = 0; j < s.L; ++j) result.allowed_actions += allowed.has(static_cast<std::int64_t>(k), u * s.L + j) ? 1 : 0;
        if (st.S[k] >= scale ||
            (!result.converged && std::abs(st.change[k]) >= settings.tolerance * std::max(1.0, st.S[k]))) {  // undecided: keep μ0
          result.expected_steps[out] = infinite_steps;
          ++result.undecided_slots;
          continue;
        }
        result.expected_steps[out] = st.S[k];
        // μ0 keeps its place unless another allowed action is better by more than rounding.
        if (st.best_input[k] < 0 || st.mu0_value[k] <= st.S[k] * (1.0 + 1e-9) + 1e-9) {
          result.expected_steps[out] = std::min(st.S[k], st.mu0_value[k]);
          continue;
        }
        if (result.input[out] != st.best_input[k] || result.next_layer[out] != st.best_layer[k]) ++result.changed_slots;
        result.input[out] = st.best_input[k];
        result.next_layer[out] = st.best_layer[k];
      }
  return result;
}

}  // namespace

ProgressChoice progress_policy(const Abstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings) {
  const SlotLayout s = make_slot_layout(dfa, layers, abstraction.num_cells(), abstraction.num_inputs());
  ExactSource source{abstraction, thread_count(settings.threads)};
  return choose(s, source, dfa, successors, delta, layers, inside, bound, settings);
}

ProgressChoice progress_policy(const SeparableAbstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings) {
  const SlotLayout s = make_slot_layout(dfa, layers, abstraction.num_cells, abstraction.num_inputs());
  FastSource<SeparableAbstraction> source{abstraction, thread_count(settings.threads), {}, {}, nullptr, 0};
  return choose(s, source, dfa, successors, delta, layers, inside, bound, settings);
}

ProgressChoice progress_policy(const BlockAbstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings) {
  const SlotLayout s = make_slot_layout(dfa, layers, abstraction.num_cells, abstraction.num_inputs());
  FastSource<BlockAbstraction> source{abstraction, thread_count(settings.threads), {}, {}, nullptr, 0};
  return choose(s, source, dfa, successors, delta, layers, inside, bound, settings);
}

ProgressChoice progress_policy(const SnappedAbstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings) {
  const SlotLayout s = make_slot_layout(dfa, layers, abstraction.num_cells, abstraction.num_inputs());
  SnappedSource source{abstraction, thread_count(settings.threads), {}, {}, 0};
  return choose(s, source, dfa, successors, delta, layers, inside, bound, settings);
}

std::vector<double> progress_evaluation_start(const RobustDpResult& bound, const ProgressChoice& choice, double slack) {
  std::vector<double> start = bound.value;
  for (size_t k = 0; k < start.size(); ++k) {
    if (bound.input[k] < 0) continue;  // accepting, inactive or absent: not a slot of the DP
    start[k] = std::max(0.0, start[k] - 2.0 * slack * choice.last_iterate[k]);
  }
  return start;
}

}  // namespace mlsr
