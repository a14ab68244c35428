// The checkpoint of a synthesis on disk (issue #36; docs/checkpoint.md): the DP's state
// (synth/dp/dp_checkpoint.hpp) in DIR/dp_state.h5, an HDF5 file written atomically (temporary
// name, then rename) and sealed like the policy files (common/files/hdf5_seal.hpp), with what
// identifies the run it belongs to: the mlsr version, the problem's text verbatim and the DP's
// inputs that decide its numbers (sizes, abstraction method, δ, the solver's settings after the
// memory check). A checkpoint is only used for the identical run; anything else — another
// version, problem or input, an unsealed, damaged or truncated file — is refused with an
// Error naming what differs, never silently replaced by a fresh start.
#pragma once

#include <optional>
#include <string>

#include "synth/dp/dp_checkpoint.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// What a checkpoint must match to be resumed.
struct CheckpointIdentity {
  std::string mlsr_version, problem_text, dp_inputs;
};

// The identity of the DP of synthesis s with settings dp (after dp_settings: memory decisions
// included). The thread count is not part of it: the values never depend on it.
CheckpointIdentity checkpoint_identity(const Synthesis& s, const RobustDpSettings& dp);

// The checkpoint file in a checkpoint folder.
std::string checkpoint_file(const std::string& dir);

// Writes state and identity into DIR (created if missing) atomically. Throws Error.
void write_dp_checkpoint(const std::string& dir, const CheckpointIdentity& id, const DpCheckpointState& state);

// The state in DIR when DIR holds a checkpoint (nullopt when DIR or its file does not exist).
// Throws Error (bad input) naming the file and what differs when it is not this run's or damaged.
std::optional<DpCheckpointState> read_dp_checkpoint(const std::string& dir, const CheckpointIdentity& id);

// Removes the checkpoint file and DIR when that leaves it empty (after the result is written).
void remove_checkpoint(const std::string& dir);

}  // namespace mlsr
