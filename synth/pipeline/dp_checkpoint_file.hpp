// The checkpoint of a synthesis on disk (issue #36; docs/checkpoint.md): the DP's state
// (synth/dp/dp_checkpoint.hpp) in DIR/dp_state.h5 (under mpirun: each rank's slab in
// DIR/dp_state.rank<R>.h5), an HDF5 file written atomically (temporary name, then rename;
// under mpirun the ranks rename only once all have written) and sealed like the policy files
// (common/files/hdf5_seal.hpp), with what identifies the run it belongs to: the mlsr version,
// the problem's text (verbatim but for its leading comment lines, which name a layer search's
// seconds in a problem it wrote) and the DP's inputs that decide its numbers (sizes, abstraction
// method, δ, the solver's settings after the memory check; under mpirun the number of ranks,
// the rank and its slab). A checkpoint is only used for the identical run; anything else —
// another version, problem, input or number of processes, an unsealed, damaged or truncated
// file — is refused with an Error naming what differs, never silently replaced by a fresh start.
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "common/core/communicator.hpp"
#include "synth/dp/dp_checkpoint.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// What a checkpoint must match to be resumed.
struct CheckpointIdentity {
  std::string mlsr_version, problem_text, dp_inputs;
  int rank = 0, ranks = 1;  // this process under mpirun (ranks 1: one process)
};

// The identity of the DP of synthesis s with settings dp (after dp_settings: memory decisions
// included). The thread count is not part of it: the values never depend on it.
// Distributed (s.slab and comm): also the number of ranks, this rank and its slab.
CheckpointIdentity checkpoint_identity(const Synthesis& s, const RobustDpSettings& dp, const Communicator* comm = nullptr);

// The checkpoint file of rank `rank` of `ranks` in a checkpoint folder (ranks 1: dp_state.h5).
std::string checkpoint_file(const std::string& dir, int rank = 0, int ranks = 1);

// Writes state and identity into DIR (created if missing) atomically. Throws Error.
// all_written (distributed; collective): called with whether this rank's temporary file is
// complete, returns whether every rank's is; the file is renamed into place only then, so
// the ranks' files are of the same sweep (else each rank keeps its previous one and throws).
void write_dp_checkpoint(const std::string& dir, const CheckpointIdentity& id, const DpCheckpointState& state,
                         const std::function<bool(bool)>& all_written = {});

// The state in DIR when DIR holds a checkpoint (nullopt when DIR or its file does not exist).
// Throws Error (bad input) naming the file and what differs when it is not this run's or damaged.
std::optional<DpCheckpointState> read_dp_checkpoint(const std::string& dir, const CheckpointIdentity& id);

// A checkpoint of the other layout in DIR (dp_state.h5 in a distributed run, dp_state.rank0.h5
// in one process) is refused too: it is resumed only with the number of processes that wrote it.

// Removes this rank's checkpoint file and DIR when that leaves it empty (after the result is written).
void remove_checkpoint(const std::string& dir, int rank = 0, int ranks = 1);

}  // namespace mlsr
