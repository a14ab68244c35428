#include "synth/report/synth_report.hpp"

#include <algorithm>
#include <cmath>

#include "common/abstraction/block_abstraction.hpp"
#include "common/files/json_values.hpp"
#include "synth/report/policy_summary_json.hpp"
#include "synth/report/relation_choice_json.hpp"

namespace mlsr {
namespace {

// The synthesis's figures: the solver, the stages' times, the abstraction, δ and the reduction.
// One phase's cost; multiply-adds only where the kernel counts them (the block mode), else null.
nlohmann::json phase_json(std::int64_t sweeps, double seconds, double multiply_adds) {
  nlohmann::json j = {{"sweeps", sweeps}, {"seconds", seconds}, {"multiply_adds", nullptr}};
  if (multiply_adds >= 0.0) j["multiply_adds"] = multiply_adds;
  return j;
}

nlohmann::json phase_json(const DpPhaseCost& c) { return phase_json(c.sweeps, c.seconds, c.multiply_adds); }

// What each phase of the DP cost (docs/solver.md): phase 1 with its policy steps, the interval
// check, phase 2, the bound within the horizon, the progress optimisation.
nlohmann::json dp_phases_json(const Synthesis& s) {
  const bool block = s.choice.method == AbstractionMethod::block;
  return {{"value_iteration", phase_json(s.dp.value_iteration_cost)},
          {"upper_check", phase_json(s.dp.upper_check_cost)},
          {"policy_evaluation", phase_json(s.dp.policy_evaluation_cost)},
          {"horizon", phase_json(s.horizon.sweeps, s.horizon.seconds, block ? s.horizon.block_multiply_adds : -1.0)},
          {"progress", phase_json(s.progress.sweeps + s.progress.evaluation_sweeps, s.progress.seconds, -1.0)}};
}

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
  j["dp_phases"] = dp_phases_json(s);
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
  if (s.relation_choice) j["relation_choice"] = relation_choice_json(*s.relation_choice);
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

}  // namespace

nlohmann::json to_json(const SynthReport& r) {
  const Synthesis& s = *r.synthesis;
  const PolicyTable& table = *r.table;
  nlohmann::json j = synthesis_json(s, r.output);
  const std::vector<std::int64_t>& peaks = r.peak_memory_by_process;
  j["peak_memory_bytes"] = peaks.empty() ? 0 : *std::max_element(peaks.begin(), peaks.end());  // the largest process's
  j["peak_memory_bytes_by_process"] = peaks;
  j["threads"] = r.threads;
  j["processes"] = r.processes;
  if (s.slab) j["halo_bytes_per_sweep"] = s.halo_bytes;
  j["warnings"] = s.warnings;
  if (s.progress.applied) j["progress"] = progress_json(s, table);
  add_policy_summary(j, table, summarize_policy(table));
  return j;
}

}  // namespace mlsr
