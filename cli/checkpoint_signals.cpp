#include "cli/checkpoint_signals.hpp"

#include <atomic>
#include <csignal>
#include <cstring>

#include "common/core/interruption.hpp"

namespace mlsr::cli {
namespace {

std::atomic<bool> stop_signal{false};
struct sigaction previous_term, previous_int;

extern "C" void on_stop_signal(int) { stop_signal.store(true); }

bool stop_requested() { return stop_signal.load(); }

}  // namespace

void add_checkpoint_options(CLI::App* sub, std::string& dir, double& every) {
  sub->add_option("--checkpoint", dir,
                  "folder for checkpoints of the DP: written atomically every --checkpoint-every seconds at a "
                  "value-iteration sweep, at the end of value iteration and on SIGTERM/SIGINT (then exit 1); the same "
                  "command resumes from it. The stages before the DP, the policy steps, the interval check, policy "
                  "evaluation, the progress optimisation and a layer search restart from their start (bit for bit "
                  "the same result); removed once the policy file is written. Under mpirun each process writes its slab's part");
  sub->add_option("--checkpoint-every", every, "seconds between two checkpoints (default 300)")
      ->check(CLI::NonNegativeNumber);
}

CheckpointSignals::CheckpointSignals(const std::string& dir) : dir_(dir) {
  if (dir_.empty()) return;
  stop_signal.store(false);
  struct sigaction action;
  std::memset(&action, 0, sizeof action);
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESETHAND;  // a second signal ends the process at once
  sigaction(SIGTERM, &action, &previous_term);
  sigaction(SIGINT, &action, &previous_int);
  set_interruption_check(&stop_requested);
}

CheckpointSignals::~CheckpointSignals() {
  if (dir_.empty()) return;
  set_interruption_check(nullptr);
  sigaction(SIGTERM, &previous_term, nullptr);
  sigaction(SIGINT, &previous_int, nullptr);
}

void CheckpointSignals::explain(const Error& e) const {
  if (dir_.empty() || std::string(e.what()) != interrupted_message) return;
  throw Error("stopped by a signal: no policy file was written; the checkpoint in '" + dir_ +
              "' is kept (if the DP had reached one): run the same command again to resume from it");
}

}  // namespace mlsr::cli
