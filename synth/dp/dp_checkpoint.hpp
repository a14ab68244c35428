// The DP's state at a sweep boundary and the hooks a checkpointing caller gives the solver
// (issue #36; docs/checkpoint.md). The solver (dp_run.hpp) fills a DpCheckpointState at
// phase 1's sweep boundaries where no candidate (extrapolation or policy step) is pending,
// and when phase 1 has ended (before the interval check), each time when `due` says so or a
// stop was asked for; the arrays are the workspace's own, lent for the call of `write` (no
// copy: hold no reference after it returns). From such a state it
// continues exactly as the run that wrote it would have (the same bits, whatever the thread
// count: the values never depend on it). The interval check and phase 2 are not checkpointed
// inside: a resume from the end of phase 1 runs them again from their start (deterministic).
// The file that holds a state is the caller's (synth/pipeline/dp_checkpoint_file.hpp).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

namespace mlsr {

// Where in the DP a state was taken.
enum class DpCheckpointPhase : std::int64_t {
  value_iteration = 1,  // a sweep boundary of phase 1 (no candidate pending)
  after_value_iteration = 2,  // phase 1 has ended; the interval check and phase 2 are next
};

// The DP's phase at a sweep (the hook `at_sweep`, for tests that stop a run at a chosen point).
enum class DpSweepPhase { value_iteration, policy_step, upper_check, policy_evaluation };

// Everything the solver needs to go on exactly (the names those of dp_run.hpp's members).
struct DpCheckpointState {
  DpCheckpointPhase phase = DpCheckpointPhase::value_iteration;
  // The sizes of the workspace (a check that the state fits the run).
  std::int64_t cells = 0, layers = 0, active_states = 0, inputs = 0;
  // The workspace slots: values, choices, the last two sweeps' changes; saved_V (the values
  // before the last policy step) only when phase 1's last check was that of a policy step.
  std::vector<double> V, difference, previous_difference, saved_V;
  std::vector<std::int32_t> choice_input, choice_layer;
  // Phase 1's iteration state (DpRun::IterationState) and the solver's scalars.
  bool certified = true, ended_by_policy_step = false;
  double theta = 0.0, previous_change = -1.0, previous_ratio = -1.0;
  std::int64_t plain = 0, policy_wait = 0, policy_backoff = 8, run_count = 0;
  std::vector<double> run;      // IterationState::run (run_window entries)
  std::vector<double> ratios;   // DpRun::ratios (recent entries)
  std::int64_t ratio_count = 0;
  double step_margin = 0.0, step_taken_at = 0.0;
  // The result's counters so far.
  std::int64_t iterations = 0, extrapolations_accepted = 0, extrapolations_rejected = 0;
  std::int64_t policy_steps_accepted = 0, policy_steps_rejected = 0, policy_sweeps = 0;
  bool converged = false, result_certified = false;
  double residual = 0.0;
};

// The hooks of a checkpointing run (RobustDpSettings::checkpoint; not owned). Any may be empty.
struct DpCheckpoint {
  // Continue from this state instead of V ≡ 0. The solver takes its arrays (they are empty
  // after the start), so that a resumed run holds them once, as the workspace.
  DpCheckpointState* resume = nullptr;
  // Asked at each phase-1 sweep boundary where a state can be taken: write one now (the
  // interval has passed, or a stop was asked for).
  std::function<bool()> due;
  std::function<void(const DpCheckpointState&)> write;
  // Called before every sweep with its phase and the sweep count of that phase (tests).
  std::function<void(DpSweepPhase, std::int64_t)> at_sweep;
};

}  // namespace mlsr
