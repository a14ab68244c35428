// `mlsr synth PROBLEM -o POLICY.h5 [--threads N] [--memory-limit GIB] [--json]`:
// the whole synthesis; writes the policy table atomically (SPEC §7, §11).

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/mpi_session.hpp"
#include "common/core/error.hpp"
#include "common/core/memory.hpp"
#include "common/files/policy_table.hpp"
#include "cli/checkpoint_signals.hpp"
#include "cli/tuned_synthesis.hpp"
#include "synth/pipeline/dp_checkpoint_file.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/report/synth_report.hpp"

namespace mlsr::cli {

namespace {

struct SynthOptions {
  std::string problem, output, report, checkpoint;
  double checkpoint_every = 300.0;
  int threads = 0;
  double memory_limit_gib = 0;
  bool json = false;
};

// The text report of a synthesis (j: its JSON, for the figures computed there).
void print_synthesis_text(const Synthesis& s, const PolicyTable& table, const PolicySummary& summary,
                          const nlohmann::json& j, const Problem& problem, const std::string& output) {
  std::printf("wrote %s\n", output.c_str());
  std::printf("cells %lld, inputs %d, DFA states %d, layers %d; abstraction %s, %lld stored entries (%s)\n",
              static_cast<long long>(s.grid.num_cells), static_cast<int>(s.inputs.rows()), s.dfa.num_states,
              s.problem.num_layers(), abstraction_method_name(s.choice.method),
              static_cast<long long>(s.stored_entries), s.choice.reason.c_str());
  if (s.relation_choice) std::printf("relation chosen by \"auto\": %s\n", s.relation_choice->reason.c_str());
  std::printf("value iteration: %lld sweeps, %s (residual %.3g), %lld extrapolations kept, %lld rejected; %s\n",
              static_cast<long long>(s.dp.iterations), s.dp.converged ? "converged" : "NOT converged",
              s.dp.residual, static_cast<long long>(s.dp.extrapolations_accepted),
              static_cast<long long>(s.dp.extrapolations_rejected),
              s.dp.certified ? "values certified by the last sweep" : "last sweep not monotone");
  if (s.dp.upper_certified)
    std::printf("interval check: %lld sweeps, certified gap (upper − lower, max over states) %.3g\n",
                static_cast<long long>(s.dp.upper_iterations), s.dp.gap);
  else if (s.dp.upper_iterations > 0)
    std::printf("interval check: %lld sweeps, no upper bound certified (no gap reported)\n",
                static_cast<long long>(s.dp.upper_iterations));
  if (s.dp.evaluation_iterations > 0)
    std::printf("policy evaluation: %lld sweeps, %s\n", static_cast<long long>(s.dp.evaluation_iterations),
                s.dp.evaluation_converged ? "converged" : "NOT converged");
  if (s.progress.applied)
    std::printf("progress (slack %.3g): %lld + %lld sweeps, %lld slots changed, %lld undecided; bound drop %.3g "
                "(at the cell centres %.3g)%s\n",
                s.progress.slack, static_cast<long long>(s.progress.sweeps),
                static_cast<long long>(s.progress.evaluation_sweeps), static_cast<long long>(s.progress.changed_slots),
                static_cast<long long>(s.progress.undecided_slots), table.progress_drop, table.progress_initial_drop,
                j["progress"]["expected_steps_at_initial_state"].is_number()
                    ? (", expected steps from x0 " + std::to_string(j["progress"]["expected_steps_at_initial_state"].get<double>())).c_str()
                    : "");
  std::printf("time %.3f s (abstraction %.3f, DFA %.3f, similarity %.3f, DP %.3f), peak memory %s\n",
              s.seconds.total, s.seconds.abstraction, s.seconds.dfa + s.seconds.labels, s.seconds.similarity, s.seconds.dp,
              format_bytes(j["peak_memory_bytes"].get<std::int64_t>()).c_str());
  std::printf("max lower bound over cell centres: %.6f\n", summary.max_initial_lower_bound);
  if (j.contains("bound_at_initial_state")) {
    std::printf("lower bound at x0 = %s: %.6f", j["initial_state"].dump().c_str(),
                j["bound_at_initial_state"].get<double>());
    if (summary.threshold_met)
      std::printf(" (threshold %.4g %s)", *problem.threshold, j["threshold_met"].get<bool>() ? "met" : "NOT met");
    if (table.horizon > 0)
      std::printf("; within %lld steps: %.6f", static_cast<long long>(table.horizon),
                  summary.at_initial_state->horizon_bound);
    std::printf("\n");
  }
  if (table.horizon > 0)
    std::printf("bound within the verifier's horizon of %lld steps: %lld policy-only sweeps (%s)\n",
                static_cast<long long>(table.horizon), static_cast<long long>(table.horizon_sweeps),
                s.horizon.direct ? "the undecided probability, then the policy's own value from 0"
                                 : "the undecided probability and its geometric tail");
}

void run_synth(const SynthOptions& opts) {
  const SynthOptions* o = &opts;
  const Problem problem = load_problem(o->problem);
  SynthesisOptions options;
  // Under mpirun (docs/distributed.md): slabs per rank, --memory-limit per rank; rank 0
  // logs, assembles the policy and writes the file (the same file as one process's).
  options.communicator = communicator();
  options.progress = is_root();
  options.threads = o->threads;
  if (o->memory_limit_gib > 0) options.memory_limit_bytes = static_cast<std::int64_t>(o->memory_limit_gib * (1 << 30));
  if (options.communicator && options.progress)
    std::fprintf(stderr, "mlsr: distributed over %d processes (slabs of the first grid axis)\n", options.communicator->size());
  const CheckpointSignals signals(o->checkpoint);
  options.checkpoint_dir = o->checkpoint;
  options.checkpoint_every = o->checkpoint_every;
  Synthesis s = [&] {
    try {
      return synthesize_problem(problem, options, o->report);
    } catch (const Error& e) {
      signals.explain(e);
      throw;
    }
  }();
  // Per-process peaks, collected on rank 0 after it wrote the file (its peak includes that).
  auto process_peaks = [&options] {
    std::vector<std::int64_t> peaks(static_cast<size_t>(options.communicator ? options.communicator->size() : 1));
    const std::int64_t mine = peak_resident_bytes();
    if (options.communicator) options.communicator->allgather(&mine, 1, peaks.data());
    else peaks[0] = mine;
    return peaks;
  };
  const int ranks = s.slab && options.communicator ? options.communicator->size() : 1;
  const int rank = ranks > 1 ? options.communicator->rank() : 0;
  if (!is_root()) {
    process_peaks();  // after rank 0 wrote the policy file: this rank's checkpoint is done with
    if (!o->checkpoint.empty()) remove_checkpoint(o->checkpoint, rank, ranks);
    return;
  }
  if (s.slab)
    std::fprintf(stderr, "mlsr: halo exchange %s per sweep over all processes (%lld sweeps)\n",
                 format_bytes(s.halo_bytes).c_str(), static_cast<long long>(s.dp.sweeps()));
  for (const auto& w : s.warnings) std::cerr << "mlsr: warning: " << w << "\n";
  const PolicyTable table = make_policy_table(s);
  if (s.slab) {
    // The table holds the gathered arrays now; rank 0's peak is then that of one copy.
    std::vector<double>().swap(s.dp.value);
    std::vector<std::int32_t>().swap(s.dp.input);
    std::vector<std::int32_t>().swap(s.dp.next_layer);
  }
  write_policy_file(o->output, table);
  if (!o->checkpoint.empty()) remove_checkpoint(o->checkpoint, rank, ranks);

  const SynthReport report{&s, &table, o->output, process_peaks(), s.threads,
                           options.communicator ? options.communicator->size() : 1};
  const nlohmann::json j = to_json(report);
  const PolicySummary summary = summarize_policy(table);
  if (o->json)
    std::cout << j.dump(2) << "\n";
  else
    print_synthesis_text(s, table, summary, j, problem, o->output);
}

}  // namespace

void add_synth_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<SynthOptions>();
  auto* sub = app.add_subcommand("synth", "Synthesise a controller and its guaranteed lower bound");
  sub->add_option("PROBLEM", o->problem, "problem file (TOML)")->required();
  sub->add_option("-o,--output", o->output, "policy file to write (HDF5)")->required();
  sub->add_option("--threads", o->threads, "OpenMP threads (default: all cores)")->check(CLI::NonNegativeNumber);
  sub->add_option("--memory-limit", o->memory_limit_gib, "memory limit in GiB (default: 80 % of RAM)")->check(CLI::PositiveNumber);
  sub->add_option("--report", o->report, "with [layers_auto]: directory for the layer search's report");
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  add_checkpoint_options(sub, o->checkpoint, o->checkpoint_every);
  sub->callback([o, &exit_code] {
    run_synth(*o);
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
