// `mlsr synth PROBLEM -o POLICY.h5 [--threads N] [--memory-limit GIB] [--json]`:
// the whole synthesis; writes the policy table atomically (SPEC §7, §11).
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/json_util.hpp"
#include "cli/mpi_session.hpp"
#include "common/core/error.hpp"
#include "common/core/memory.hpp"
#include "common/files/policy_table.hpp"
#include "cli/tuned_synthesis.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr::cli {

namespace {

struct SynthOptions {
  std::string problem, output, report;
  int threads = 0;
  double memory_limit_gib = 0;
  bool json = false;
};

// The synthesis's figures: the solver, the stages' times, the abstraction, δ and the reduction.
nlohmann::json synthesis_json(const Synthesis& s, const std::string& output) {
  nlohmann::json j;
  j["output"] = output;
  j["iterations"] = s.dp.iterations;
  j["converged"] = s.dp.converged;
  j["residual"] = s.dp.residual;
  j["evaluation_iterations"] = s.dp.evaluation_iterations;
  j["evaluation_converged"] = s.dp.evaluation_converged;
  j["sweeps"] = s.dp.sweeps();
  j["certified"] = s.dp.certified;
  j["extrapolations_accepted"] = s.dp.extrapolations_accepted;
  j["extrapolations_rejected"] = s.dp.extrapolations_rejected;
  j["policy_steps_accepted"] = s.dp.policy_steps_accepted;
  j["policy_steps_rejected"] = s.dp.policy_steps_rejected;
  j["policy_sweeps"] = s.dp.policy_sweeps;
  j["upper_iterations"] = s.dp.upper_iterations;
  j["upper_certified"] = s.dp.upper_certified;
  if (s.dp.upper_certified) {
    j["gap"] = s.dp.gap;
  } else {
    j["gap"] = nullptr;
  }
  j["seconds"] = s.seconds.total;
  j["seconds_by_stage"] = {{"abstraction", s.seconds.abstraction}, {"dfa", s.seconds.dfa + s.seconds.labels},
                           {"similarity", s.seconds.similarity}, {"dp", s.seconds.dp},
                           {"horizon", s.horizon.seconds}};  // a part of dp: the bound within the horizon
  j["num_cells"] = s.grid.num_cells;
  j["num_inputs"] = s.inputs.rows();
  j["abstraction_method"] = abstraction_method_name(s.choice.method);
  j["abstraction_choice"] = s.choice.reason;
  if (s.choice.method == AbstractionMethod::separable)
    j["separable_threshold"] = separable_threshold_name(s.choice.separable);
  if (s.choice.method == AbstractionMethod::block) {
    j["blocks"] = blocks_text(s.block().blocks);
    j["block_multiply_adds_per_sweep"] = s.block().sweep_multiply_adds(s.layers.num_layers * s.dfa.num_active());
    // What the DP's sweeps did with zeros skipped (common/abstraction/block_stage.hpp), all sweeps together.
    // The DP's (the bound within the horizon's sweeps apart, synth/dp/horizon_bound.hpp).
    j["block_multiply_adds_done"] = s.block().multiply_adds_done() - s.horizon.block_multiply_adds;
    j["horizon_block_multiply_adds"] = s.horizon.block_multiply_adds;
    j["block_estimated_multiply_adds_per_sweep"] = s.choice.block_work;
  }
  j["num_dfa_states"] = s.dfa.num_states;
  j["num_layers"] = s.problem.num_layers();
  j["nonzeros"] = s.stored_entries;
  j["delta"] = to_json(s.delta);
  j["delta_overridden"] = s.delta_overridden;
  if (s.reduction)  // SPEC §12: delta above is the composed δ_ij + δ_r
    j["reduction"] = {{"full_dimension", s.reduction->model.full_dim()}, {"reduced_dimension", s.reduction->model.reduced_dim()},
                      {"epsilon", s.reduction->relation.epsilon},
                      {"delta", s.reduction->relation.delta},
                      {"grid_delta", to_json(s.reduction->grid_delta)}};
  j["dropped_mass_bound"] = s.max_truncation_bound;
  return j;
}

// The progress optimisation's figures (docs/solver.md, "Steps to acceptance").
nlohmann::json progress_json(const Synthesis& s, const PolicyTable& table) {
  nlohmann::json steps_x0 = nullptr;
  if (table.initial_state && !table.expected_steps.empty()) {
    const InitialDecision d = initial_decision(table, *table.initial_state);
    if (d.layer >= 0 && d.cell >= 0) {
      const double e = table.expected_steps[static_cast<size_t>(table.index(d.layer, d.dfa_state, d.cell))];
      if (std::isfinite(e)) steps_x0 = e;
    }
  }
  return {{"slack", s.progress.slack},
          {"sweeps", s.progress.sweeps},
          {"evaluation_sweeps", s.progress.evaluation_sweeps},
          {"evaluation_certified", s.progress.evaluation_certified},
          {"drop", table.progress_drop},
          {"initial_drop", table.progress_initial_drop},
          {"changed_slots", s.progress.changed_slots},
          {"undecided_slots", s.progress.undecided_slots},
          {"expected_steps_at_initial_state", steps_x0},
          {"seconds", s.progress.seconds}};
}

// The text report of a synthesis (j: its JSON, for the figures computed there).
void print_synthesis_text(const Synthesis& s, const PolicyTable& table, const PolicySummary& summary,
                          const nlohmann::json& j, const Problem& problem, const std::string& output) {
  std::printf("wrote %s\n", output.c_str());
  std::printf("cells %lld, inputs %d, DFA states %d, layers %d; abstraction %s, %lld stored entries (%s)\n",
              static_cast<long long>(s.grid.num_cells), static_cast<int>(s.inputs.rows()), s.dfa.num_states,
              s.problem.num_layers(), abstraction_method_name(s.choice.method),
              static_cast<long long>(s.stored_entries), s.choice.reason.c_str());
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
  if (o->threads > 0) omp_set_num_threads(o->threads);
  const Problem problem = load_problem(o->problem);
  SynthesisOptions options;
  // Under mpirun (docs/distributed.md): slabs per rank, --memory-limit per rank; rank 0
  // logs, assembles the policy and writes the file (the same file as one process's).
  options.communicator = communicator();
  options.progress = is_root();
  if (o->memory_limit_gib > 0) options.memory_limit_bytes = static_cast<std::int64_t>(o->memory_limit_gib * (1 << 30));
  if (options.communicator && problem.layers_auto)
    throw mlsr::Error(problem.source_path + ": [layers_auto] runs in one process (the layer search is not distributed); "
                "run `mlsr tune` first or give [[layers]]");
  if (options.communicator && options.progress)
    std::fprintf(stderr, "mlsr: distributed over %d processes (slabs of the first grid axis)\n", options.communicator->size());
  Synthesis s = synthesize_problem(problem, options, o->report);
  // Per-process peaks, collected on rank 0 after it wrote the file (its peak includes that).
  auto process_peaks = [&options] {
    std::vector<std::int64_t> peaks(static_cast<size_t>(options.communicator ? options.communicator->size() : 1));
    const std::int64_t mine = peak_resident_bytes();
    if (options.communicator) options.communicator->allgather(&mine, 1, peaks.data());
    else peaks[0] = mine;
    return peaks;
  };
  if (!is_root()) {
    process_peaks();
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

  nlohmann::json j = synthesis_json(s, o->output);
  const std::vector<std::int64_t> peaks = process_peaks();
  j["peak_memory_bytes"] = *std::max_element(peaks.begin(), peaks.end());  // the largest process's
  j["peak_memory_bytes_by_process"] = peaks;
  j["threads"] = omp_get_max_threads();
  j["processes"] = options.communicator ? options.communicator->size() : 1;
  if (s.slab) j["halo_bytes_per_sweep"] = s.halo_bytes;
  j["warnings"] = s.warnings;
  if (s.progress.applied) j["progress"] = progress_json(s, table);
  const PolicySummary summary = summarize_policy(table);
  add_policy_summary(j, table, summary);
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
  sub->callback([o, &exit_code] {
    run_synth(*o);
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
