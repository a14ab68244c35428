// Checkpoints of the DP (DpRun, dp_run.hpp; synth/dp/dp_checkpoint.hpp): the state at a
// phase-1 sweep boundary taken and resumed from, the boundary's write-then-stop, and the
// test hook before each sweep. At a boundary with no candidate pending, the saved certified
// state (saved_*) is dead (the next save() overwrites it before any restore()), W, V_next and
// the kernels' buffers are rebuilt by the next sweep, and the selectors and used inputs by the
// next policy step; what the solver reads afterwards is what the state holds.
#include <algorithm>
#include <string>
#include <type_traits>

#include "common/core/error.hpp"
#include "common/core/interruption.hpp"
#include "synth/dp/dp_run.hpp"

namespace mlsr {
namespace dp {

void DpRun::write_checkpoint(const IterationState& s, DpCheckpointPhase phase) {
  DpCheckpointState c;
  c.phase = phase;
  c.cells = w.N;
  c.layers = w.L;
  c.active_states = w.A;
  c.inputs = w.M;
  c.certified = s.certified;
  c.ended_by_policy_step = ended_by_policy_step;
  c.theta = s.theta;
  c.previous_change = s.previous_change;
  c.previous_ratio = s.previous_ratio;
  c.plain = s.plain;
  c.policy_wait = s.policy_wait;
  c.policy_backoff = s.policy_backoff;
  c.run.assign(s.run, s.run + IterationState::run_window);
  c.run_count = s.run_count;
  c.ratios.assign(ratios, ratios + recent);
  c.ratio_count = ratio_count;
  c.step_margin = step_margin;
  c.step_taken_at = step_taken_at;
  c.iterations = result.iterations;
  c.extrapolations_accepted = result.extrapolations_accepted;
  c.extrapolations_rejected = result.extrapolations_rejected;
  c.policy_steps_accepted = result.policy_steps_accepted;
  c.policy_steps_rejected = result.policy_steps_rejected;
  c.policy_sweeps = result.policy_sweeps;
  c.converged = result.converged;
  c.residual = result.residual;
  // The arrays lent by swapping (and swapped back, also when the write throws).
  const bool with_saved = ended_by_policy_step;  // the interval check's first start reads saved_V
  auto lend = [&] {
    c.V.swap(w.V);
    c.difference.swap(w.difference);
    c.previous_difference.swap(w.previous_difference);
    c.choice_input.swap(w.choice_input);
    c.choice_layer.swap(w.choice_layer);
    if (with_saved) c.saved_V.swap(w.saved_V);
  };
  lend();
  try {
    checkpoint->write(c);
  } catch (...) {
    lend();
    throw;
  }
  lend();
}

namespace {

void check_size(const char* what, std::int64_t stored, std::int64_t here) {
  if (stored != here)
    throw Error("the checkpoint does not fit this run: its " + std::string(what) + " is " + std::to_string(stored) +
                ", this run's " + std::to_string(here));
}

}  // namespace

void DpRun::resume_from(DpCheckpointState& c, IterationState& s) {
  check_size("number of cells", c.cells, w.N);
  check_size("number of layers", c.layers, w.L);
  check_size("number of active DFA states", c.active_states, w.A);
  check_size("number of inputs", c.inputs, w.M);
  const auto size = static_cast<std::int64_t>(w.V.size());
  check_size("value array's length", static_cast<std::int64_t>(c.V.size()), size);
  check_size("change array's length", static_cast<std::int64_t>(c.difference.size()), size);
  check_size("previous change array's length", static_cast<std::int64_t>(c.previous_difference.size()), size);
  check_size("input array's length", static_cast<std::int64_t>(c.choice_input.size()), size);
  check_size("layer array's length", static_cast<std::int64_t>(c.choice_layer.size()), size);
  check_size("policy step's start length", static_cast<std::int64_t>(c.saved_V.size()), c.ended_by_policy_step ? size : 0);
  check_size("extrapolation window", static_cast<std::int64_t>(c.run.size()), IterationState::run_window);
  check_size("rate window", static_cast<std::int64_t>(c.ratios.size()), recent);
  // Taken, not copied: the workspace's arrays (of the same lengths) go to c and are freed.
  auto take = [](auto& slot, auto& stored) {
    slot.swap(stored);
    std::decay_t<decltype(stored)>().swap(stored);
  };
  take(w.V, c.V);
  take(w.difference, c.difference);
  take(w.previous_difference, c.previous_difference);
  take(w.choice_input, c.choice_input);
  take(w.choice_layer, c.choice_layer);
  if (c.ended_by_policy_step) {
    take(w.saved_V, c.saved_V);
    candidate.assign(w.V.size(), 0.0);  // the interval check's second start solves into it
  }
  s.certified = c.certified;
  ended_by_policy_step = c.ended_by_policy_step;
  s.theta = c.theta;
  s.previous_change = c.previous_change;
  s.previous_ratio = c.previous_ratio;
  s.plain = static_cast<int>(c.plain);
  s.policy_wait = c.policy_wait;
  s.policy_backoff = c.policy_backoff;
  std::copy(c.run.begin(), c.run.end(), s.run);
  s.run_count = static_cast<int>(c.run_count);
  std::copy(c.ratios.begin(), c.ratios.end(), ratios);
  ratio_count = static_cast<int>(c.ratio_count);
  step_margin = c.step_margin;
  step_taken_at = c.step_taken_at;
  result.iterations = c.iterations;
  result.extrapolations_accepted = c.extrapolations_accepted;
  result.extrapolations_rejected = c.extrapolations_rejected;
  result.policy_steps_accepted = c.policy_steps_accepted;
  result.policy_steps_rejected = c.policy_steps_rejected;
  result.policy_sweeps = c.policy_sweeps;
  result.converged = c.converged;
  result.residual = c.residual;
}

void DpRun::checkpoint_boundary(const IterationState& s, DpCheckpointPhase phase) {
  if (!defer_stop) return;
  // Distributed: every rank decides the same (a stop asked of one rank, or one rank's interval
  // passed, is all ranks'), so all write their slab's state at this boundary and all stop.
  double asked[2] = {interruption_requested() ? 1.0 : 0.0, checkpoint->due && checkpoint->due() ? 1.0 : 0.0};
  if (comm) comm->max(asked, 2);
  if (asked[0] > 0.0 || asked[1] > 0.0) write_checkpoint(s, phase);
  if (asked[0] > 0.0) throw Error(interrupted_message);  // as check_interruption, on every rank
}

void DpRun::announce_sweep() {
  // Phase 1's linear sweeps are those of its policy steps.
  const DpSweepPhase phase = stage == DpSweepPhase::value_iteration && w.linear ? DpSweepPhase::policy_step : stage;
  const std::int64_t count = ++stage_sweeps[static_cast<int>(phase)];
  if (checkpoint->at_sweep) checkpoint->at_sweep(phase, count);
}

}  // namespace dp
}  // namespace mlsr
