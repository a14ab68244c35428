#include "synth/pipeline/checkpoint_stage.hpp"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <optional>

#include "common/core/interruption.hpp"
#include "synth/pipeline/dp_checkpoint_file.hpp"
#include "synth/pipeline/pipeline_stage.hpp"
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

RobustDpResult solve_checkpointed_dp(const Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options) {
  const std::string& dir = options.checkpoint_dir;
  const CheckpointIdentity id = checkpoint_identity(s, dp);
  const std::optional<DpCheckpointState> resume = read_dp_checkpoint(dir, id);
  if (resume)
    std::fprintf(stderr, "mlsr: resuming from sweep %lld (%s) of the checkpoint in %s\n",
                 static_cast<long long>(resume->iterations),
                 resume->phase == DpCheckpointPhase::value_iteration ? "value iteration"
                                                                     : "value iteration done; the interval check is next",
                 dir.c_str());
  DpCheckpoint hooks;
  hooks.resume = resume ? &*resume : nullptr;
  auto last = Clock::now();
  hooks.due = [&] { return since(last) >= options.checkpoint_every; };
  hooks.write = [&](const DpCheckpointState& c) {
    const auto t = Clock::now();
    write_dp_checkpoint(dir, id, c);
    last = Clock::now();
    if (options.progress || interruption_requested())
      std::fprintf(stderr, "mlsr: checkpoint of sweep %lld written to %s (%.2f s)\n", static_cast<long long>(c.iterations),
                   dir.c_str(), since(t));
  };
  if (const std::optional<TestStop> stop = test_stop())
    hooks.at_sweep = [stop = *stop](DpSweepPhase phase, std::int64_t sweep) {
      if (stop.point == phase_name(phase) && sweep == stop.sweep) std::raise(stop.signal);
    };
  RobustDpSettings with = dp;
  with.checkpoint = &hooks;
  return solve_robust_dp(s, s.layers, with);
}

}  // namespace mlsr
