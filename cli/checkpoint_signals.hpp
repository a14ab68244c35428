// The command line's side of checkpoints (docs/checkpoint.md): the options --checkpoint DIR and
// --checkpoint-every SECONDS, and while a checkpointing command runs, SIGTERM and SIGINT turned
// into a stop request (common/core/interruption.hpp) that the DP takes at its next sweep
// boundary after writing a checkpoint; a second signal ends the process at once (the handler
// is reset). Without --checkpoint nothing is installed (a signal ends the process as before).
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "common/core/error.hpp"

namespace mlsr::cli {

void add_checkpoint_options(CLI::App* sub, std::string& dir, double& every);

class CheckpointSignals {
 public:
  // dir "": nothing. Under mpirun each rank installs its own (a signal to one rank is all
  // ranks' stop: the DP decides together, synth/dp/dp_run.hpp).
  explicit CheckpointSignals(const std::string& dir);
  ~CheckpointSignals();
  CheckpointSignals(const CheckpointSignals&) = delete;
  CheckpointSignals& operator=(const CheckpointSignals&) = delete;
  // An Error of a stop becomes the message that says how to resume (thrown); others return.
  void explain(const Error& e) const;

 private:
  std::string dir_;
};

}  // namespace mlsr::cli
