#include "synth/dp/dp_run.hpp"

#include <algorithm>
#include <cstdio>
#include <type_traits>

#include "common/core/error.hpp"
#include "common/core/interruption.hpp"
#include "common/core/thread_count.hpp"

namespace mlsr {
namespace dp {

DpRun::DpRun(const DpKernel& the_kernel, std::int64_t the_num_cells, int the_num_inputs, const Dfa& the_dfa,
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

RobustDpResult DpRun::run() {
  allocate();
  if (w.A > 0) {
    if (w.fixed && fixed->start && !w.undecided) certify_start();
    PhaseClock clock(*this);
    if (checkpoint && checkpoint->resume && checkpoint->resume->phase == DpCheckpointPhase::after_value_iteration) {
      IterationState s;
      resume_from(*checkpoint->resume, s);  // phase 1 is done; what follows runs from its start
      result.certified = s.certified;
    } else {
      result.certified = value_iteration();
    }
    if (w.undecided) result.largest_value = largest_value();
    clock.end(result.value_iteration_cost, result.iterations);
    stage = DpSweepPhase::upper_check;
    if (settings.upper_bound && result.certified && !w.fixed) upper_check();
    clock.end(result.upper_check_cost, result.upper_iterations);
    stage = DpSweepPhase::policy_evaluation;
    if ((!result.certified && !w.undecided) || settings.force_policy_evaluation) {
      w.input_used.assign(static_cast<size_t>(w.M), 0);
      for (size_t k = 0; k < w.present.size(); ++k)
        if (w.present[k] && w.choice_input[k] >= 0) w.input_used[static_cast<size_t>(w.choice_input[k])] = 1;
      policy_evaluation();
      clock.end(result.policy_evaluation_cost, result.evaluation_iterations);
    } else {
      result.evaluation_converged = true;
    }
  } else {
    result.converged = result.evaluation_converged = result.certified = true;
  }
  write_result();
  return std::move(result);
}

double DpRun::kernel_multiply_adds() const {
  const auto* block = std::get_if<const BlockAbstraction*>(&kernel);
  return block ? (*block)->multiply_adds_done() : w.multiply_adds;
}

DpRun::PhaseClock::PhaseClock(const DpRun& the_run)
    : run(the_run), since(Clock::now()), work(the_run.kernel_multiply_adds()) {}

void DpRun::PhaseClock::end(DpPhaseCost& cost, std::int64_t sweeps) {
  const auto now = Clock::now();
  const double work_now = run.kernel_multiply_adds();
  cost.sweeps = sweeps;
  cost.seconds = std::chrono::duration<double>(now - since).count();
  cost.multiply_adds = work_now >= 0.0 ? work_now - work : -1.0;
  since = now;
  work = work_now;
}

void DpRun::allocate() {
  ensure(static_cast<int>(successors.size()) == layers.num_layers, "one Q⁺ table per layer");
  ensure(delta.rows() == layers.num_layers && delta.cols() == layers.num_layers, "δ is L × L");
  static_cast<SlotLayout&>(w) = make_slot_layout(dfa, layers, num_cells, num_inputs);
  w.min_parallel_cells = settings.min_parallel_cells;
  w.threads = most_threads = thread_count(settings.threads);
  w.communication = settings.communication;
  const auto size = static_cast<size_t>(w.N * w.L * w.A);
  w.V.assign(size, 0.0);
  w.V_next.assign(size, 0.0);
  w.W.assign(size, 0.0);
  w.difference.assign(size, 0.0);
  w.previous_difference.assign(size, 0.0);
  w.choice_input.assign(size, -1);
  w.choice_layer.assign(size, -1);
  w.cell_any.assign(static_cast<size_t>(w.N), 0);
  for (std::int64_t cell = 0; cell < w.N; ++cell)
    for (int k = 0; k < w.K(); ++k)
      if (w.present[static_cast<size_t>(w.at(cell, 0, 0) + k)]) w.cell_any[static_cast<size_t>(cell)] = 1;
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
  checkpoint = settings.checkpoint;
  ensure(!checkpoint || !fixed, "checkpoints are of an optimising DP");
  if (comm) w.W_read.assign(static_cast<size_t>(comm->read_cells * w.L * w.A), 0.0);
  allocate_kernel_buffers(size);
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

void DpRun::allocate_kernel_buffers(std::size_t size) {
  std::visit(
      [&](const auto& k) {
        using Kind = std::decay_t<decltype(k)>;
        if constexpr (std::is_same_v<Kind, ExactKernel>) {
          ensure(!comm || !k.gauss_seidel, "a distributed DP runs Jacobi sweeps");
          if (!k.gauss_seidel) w.best.assign(size, -1.0);
        } else {
          constexpr bool snapped = std::is_same_v<Kind, const SnappedAbstraction*>;
          w.inside = &k->inside;
          if constexpr (!snapped) w.best.assign(size, -1.0);  // separable, block
          std::int64_t buffer_rows = w.N;
          if constexpr (snapped) buffer_rows = k->workspace_cells;
          if constexpr (!snapped) buffer_rows = std::max(buffer_rows, k->workspace_cells);  // a slab's read rows
          buffers.expectation.assign(static_cast<size_t>(buffer_rows * w.L * w.A), 0.0);
          buffers.scratch.assign(static_cast<size_t>(buffer_rows * w.L * w.A), 0.0);
        }
      },
      kernel);
}

SweepChange DpRun::kernel_sweep(bool evaluate) {
  evaluate = evaluate || w.fixed;  // a fixed policy: T̃^μ in place of T̃
  if (!w.linear) build_successor_minimum(w, dfa, successors);
  if (comm) comm->exchange(w.W.data(), w.L * w.A, w.W_read.data());
  if (!evaluate) {
    w.previous_input = w.choice_input;  // same size: no allocation after the first sweep
    w.previous_layer = w.choice_layer;
  }
  return std::visit(
      [&](const auto& k) -> SweepChange {
        using Kind = std::decay_t<decltype(k)>;
        if constexpr (std::is_same_v<Kind, ExactKernel>)
          return k.gauss_seidel && !w.linear
                     ? sweep_exact_gauss_seidel(w, *k.abstraction, dfa, successors, delta, layers, evaluate)
                     : sweep_exact_by_input(w, *k.abstraction, delta, layers, evaluate);
        else if constexpr (std::is_same_v<Kind, const SnappedAbstraction*>)
          return sweep_snapped(w, *k, buffers, delta, layers, evaluate);
        else
          return sweep_contracted(w, *k, buffers, delta, layers, evaluate);
      },
      kernel);
}

SweepChange DpRun::sweep(bool evaluate) {
  if (!defer_stop) check_interruption();  // between sweeps: a stop leaves no half-updated values behind
  if (checkpoint) announce_sweep();
  const int threads = w.threads = chooser.next();
  const auto sweep_start = Clock::now();
  // Jacobi sweeps reduce their change and flags over the ranks (one max, in
  // swap_values_and_measure_change): every rank sees the same SweepChange.
  const SweepChange change = kernel_sweep(evaluate);
  chooser.record(threads, std::chrono::duration<double>(Clock::now() - sweep_start).count());
  return change;
}

void DpRun::report(const char* what, std::int64_t sweeps, double residual, Clock::time_point phase_start,
            Clock::time_point& last_report) const {
  if (!settings.progress) return;
  const auto now = Clock::now();
  if (now - phase_start > std::chrono::seconds(2) && now - last_report > std::chrono::seconds(1)) {
    std::fprintf(stderr, "mlsr: %s sweep %lld, residual %.3g, %.1f s\n", what, static_cast<long long>(sweeps),
                 residual, std::chrono::duration<double>(now - start).count());
    last_report = now;
  }
}

void DpRun::save() {
  w.saved_V = w.V;  // same sizes: no allocation after the first time
  w.saved_input = w.choice_input;
  w.saved_layer = w.choice_layer;
}

void DpRun::restore() {
  w.V = w.saved_V;
  w.choice_input = w.saved_input;
  w.choice_layer = w.saved_layer;
}

double DpRun::rate_estimate() const {
  double r = 0.0;
  for (int k = 0; k < std::min(ratio_count, recent); ++k) r = std::max(r, ratios[k]);
  return r;
}

void DpRun::write_result() {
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

}  // namespace dp
}  // namespace mlsr
