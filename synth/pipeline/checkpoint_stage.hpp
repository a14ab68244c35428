// The DP of a final synthesis with checkpoints (issue #36; docs/checkpoint.md): resumes from
// the checkpoint in options.checkpoint_dir when there is one of this run (says so on stderr:
// "resuming from sweep K"), refuses one of another run (dp_checkpoint_file.hpp), and writes
// the DP's state there every options.checkpoint_every seconds at a phase-1 sweep boundary or
// at the end of phase 1, and at the next boundary after a stop was asked for (then the stop:
// check_interruption throws). The folder is the caller's to remove once the result is written.
// Under mpirun (options.communicator, s.slab) each rank keeps its slab's state in its own file
// (dp_checkpoint_file.hpp); the ranks checkpoint and stop at the same boundary (the DP decides
// together), rename their files only once all have written, and resume only when all hold a
// checkpoint of the same sweep and phase.
//
// Tests stop a run at a chosen point with the hidden environment variable
// MLSR_TEST_STOP_AT=PHASE:N[:TERM] (PHASE value_iteration, policy_step, upper_check,
// policy_evaluation: before that phase's N-th sweep of this process; progress: when the
// progress optimisation starts; abstraction: when the abstraction is built, before the DP and
// any checkpoint; N ignored for these two): the process raises SIGKILL (or SIGTERM) on itself.
#pragma once

#include <optional>
#include <string>

#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/dp_checkpoint_file.hpp"
#include "synth/pipeline/pipeline_stage.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// The checkpoint hooks of one DP (RobustDpSettings::checkpoint = hooks()): reads the folder's
// state at construction (collective under mpirun), writes when due. Lives as long as the DP.
class CheckpointSession {
 public:
  CheckpointSession(const Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options);
  CheckpointSession(const CheckpointSession&) = delete;
  CheckpointSession& operator=(const CheckpointSession&) = delete;
  const DpCheckpoint* hooks() const { return &hooks_; }

 private:
  CheckpointIdentity id_;
  std::optional<DpCheckpointState> resume_;
  DpCheckpoint hooks_;
  pipeline::Clock::time_point last_;
};

RobustDpResult solve_checkpointed_dp(const Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options);

// The test stop of MLSR_TEST_STOP_AT at a named point outside the DP's sweeps ("progress",
// "abstraction").
void test_stop_point(const std::string& point);

}  // namespace mlsr
