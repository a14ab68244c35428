#include "synth/pipeline/checkpoint_stage.hpp"

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <vector>

#include "common/core/error.hpp"
#include "common/core/interruption.hpp"
#include "synth/pipeline/synthesis_dp.hpp"

namespace mlsr {

using pipeline::Clock;
using pipeline::since;

namespace {

const char* phase_name(DpSweepPhase phase) {
  switch (phase) {
    case DpSweepPhase::value_iteration: return "value_iteration";
    case DpSweepPhase::policy_step: return "policy_step";
    case DpSweepPhase::upper_check: return "upper_check";
    case DpSweepPhase::policy_evaluation: return "policy_evaluation";
  }
  return "";
}

// MLSR_TEST_STOP_AT=PHASE:N[:TERM], parsed: the point, the sweep, the signal.
struct TestStop {
  std::string point;
  long long sweep = 0;
  int signal = SIGKILL;
};

std::optional<TestStop> test_stop() {
  const char* text = std::getenv("MLSR_TEST_STOP_AT");
  if (!text || !*text) return std::nullopt;
  const std::string t(text);
  TestStop stop;
  const auto colon = t.find(':');
  stop.point = t.substr(0, colon);
  if (colon != std::string::npos) {
    stop.sweep = std::atoll(t.c_str() + colon + 1);
    if (t.find(":TERM", colon + 1) != std::string::npos) stop.signal = SIGTERM;
  }
  return stop;
}

}  // namespace

void test_stop_point(const std::string& point) {
  const std::optional<TestStop> stop = test_stop();
  if (stop && stop->point == point) std::raise(stop->signal);
}

namespace {

// Under mpirun: every rank resumes from the same sweep and phase, or none does (a rank whose
// file is missing or of another boundary, e.g. a run killed between two ranks' renames).
void check_ranks_agree(Communicator& comm, const std::optional<DpCheckpointState>& resume, const std::string& dir) {
  const std::int64_t mine[3] = {resume ? 1 : 0, resume ? resume->iterations : 0,
                                resume ? static_cast<std::int64_t>(resume->phase) : 0};
  std::vector<std::int64_t> all(static_cast<size_t>(3 * comm.size()));
  comm.allgather(mine, 3, all.data());
  auto text = [&](int r) {
    const std::int64_t* a = &all[static_cast<size_t>(3 * r)];
    return a[0] == 0 ? std::string("none") : "sweep " + std::to_string(a[1]) + (a[2] == 2 ? " (value iteration done)" : "");
  };
  for (int r = 1; r < comm.size(); ++r)
    if (!std::equal(all.begin(), all.begin() + 3, all.begin() + 3 * r))
      throw Error("cannot resume from the checkpoint '" + dir + "': its processes' parts disagree (process 0: " + text(0) +
                  ", process " + std::to_string(r) + ": " + text(r) +
                  "); remove the folder to start afresh");
}

}  // namespace

CheckpointSession::CheckpointSession(const Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options)
    : id_(checkpoint_identity(s, dp, s.slab ? options.communicator : nullptr)), last_(Clock::now()) {
  const std::string& dir = options.checkpoint_dir;
  Communicator* comm = id_.ranks > 1 ? options.communicator : nullptr;
  resume_ = read_dp_checkpoint(dir, id_);
  if (comm) check_ranks_agree(*comm, resume_, dir);
  const bool say = options.progress;
  if (resume_ && (!comm || comm->rank() == 0))  // always said (once under mpirun), progress or not
    std::fprintf(stderr, "mlsr: resuming from sweep %lld (%s) of the checkpoint in %s\n",
                 static_cast<long long>(resume_->iterations),
                 resume_->phase == DpCheckpointPhase::value_iteration ? "value iteration"
                                                                      : "value iteration done; the interval check is next",
                 dir.c_str());
  hooks_.resume = resume_ ? &*resume_ : nullptr;
  const double every = options.checkpoint_every;
  hooks_.due = [this, every] { return since(last_) >= every; };
  std::function<bool(bool)> all_written;
  if (comm)
    all_written = [comm](bool written) {
      double failed = written ? 0.0 : 1.0;
      comm->max(&failed, 1);
      return failed == 0.0;
    };
  hooks_.write = [this, dir, say, all_written, comm](const DpCheckpointState& c) {
    const auto t = Clock::now();
    write_dp_checkpoint(dir, id_, c, all_written);
    if (comm) {  // every rank has renamed its part before any goes on (a stop's abort ends them all)
      double renamed = 0.0;
      comm->max(&renamed, 1);
    }
    last_ = Clock::now();
    if (say || interruption_requested())
      std::fprintf(stderr, "mlsr: checkpoint of sweep %lld written to %s (%.2f s)\n", static_cast<long long>(c.iterations),
                   dir.c_str(), since(t));
  };
  if (const std::optional<TestStop> stop = test_stop())
    hooks_.at_sweep = [stop = *stop](DpSweepPhase phase, std::int64_t sweep) {
      if (stop.point == phase_name(phase) && sweep == stop.sweep) std::raise(stop.signal);
    };
}

RobustDpResult solve_checkpointed_dp(const Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options) {
  const CheckpointSession session(s, dp, options);
  RobustDpSettings with = dp;
  with.checkpoint = session.hooks();
  return solve_robust_dp(s, s.layers, with);
}

}  // namespace mlsr
