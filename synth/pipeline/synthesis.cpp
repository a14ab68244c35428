// synthesize_layers and synthesize (synthesis.hpp): the layer stages on a prepared synthesis —
// ε-labels, layer structure, similarity and δ, the DP (distributed or not) and the progress
// optimisation. prepare_synthesis.cpp prepares, record_policy.cpp makes the policy table.
#include "synth/pipeline/synthesis.hpp"

#include <algorithm>
#include <cstdio>
#include <optional>

#include "common/core/error.hpp"
#include "synth/pipeline/checkpoint_stage.hpp"
#include "synth/pipeline/distributed_dp.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/progress_stage.hpp"
#include "synth/pipeline/pipeline_stage.hpp"

namespace mlsr {

using pipeline::Clock;
using pipeline::memory_limit;
using pipeline::since;

namespace {

// The outputs C x̂ of the cell centres whose ε-labels this process computes (all cells, or
// the slab's when distributed).
Eigen::MatrixXd labelled_outputs(const Synthesis& s) {
  const CellRange rows = s.slab.value_or(CellRange{0, s.grid.num_cells});
  Eigen::MatrixXd centers(rows.size(), s.grid.dim());
  for (std::int64_t cell = rows.first; cell < rows.end; ++cell) centers.row(cell - rows.first) = s.grid.center(cell).transpose();
  return centers * s.model.C.transpose();
}

// s.delta: the similarity's δ, or the problem's override (with a warning wherever it is below
// the computed one); with a reduction plus δ_r (union bound), the grid layers' own δ kept.
void set_delta(Synthesis& s) {
  const Problem& gp = s.grid_problem;
  s.delta = s.similarity.delta;
  if (gp.delta_override) {
    s.delta = *gp.delta_override;
    s.delta_overridden = true;
    for (int i = 0; i < gp.num_layers(); ++i)
      for (int j = 0; j < gp.num_layers(); ++j)
        if (s.delta(i, j) < s.similarity.delta(i, j) - 1e-12) {
          char m[256];
          std::snprintf(m, sizeof m,
                        "similarity.delta[%d][%d] = %.6g overrides the computed δ = %.6g: the bound is then "
                        "only as valid as the override",
                        i + 1, j + 1, s.delta(i, j), s.similarity.delta(i, j));
          s.warnings.emplace_back(m);
        }
  }
  if (s.reduction) {
    // The relation's box of x_r was enlarged by this set (ellipsoid or box): the layers must use it.
    if (!same_error_set(s.similarity.set, s.reduction->cover_set))
      throw Error(s.problem.source_path + ": the grid layers' relation set differs from the one the reduction was "
                  "quantified with; expected [similarity] D or box fixed (or the same layer 1)", ErrorKind::internal);
    // Per-step failure δ_ij + δ_r (union bound); the grid layers' own δ is kept for the verifier.
    s.reduction->grid_delta = s.delta;
    s.delta = composed_delta(s.delta, &s.reduction->relation);
  }
}

// The DP's settings for this problem and these options; warns where a sweep asked for does
// not apply, and turns the optional policy steps off when only they do not fit in memory.
RobustDpSettings dp_settings(Synthesis& s, const SynthesisOptions& options) {
  const Problem& gp = s.grid_problem;
  RobustDpSettings dp;
  dp.tolerance = gp.synthesis_tolerance;
  dp.max_iterations = options.max_iterations > 0 ? options.max_iterations : gp.max_iterations;
  dp.progress = options.progress;
  dp.threads = s.threads;
  // Gauss–Seidel is the exact mode's sweep; the fast modes sweep by input (Jacobi).
  dp.gauss_seidel = gp.gauss_seidel && s.choice.method == AbstractionMethod::exact;
  if (gp.gauss_seidel && !dp.gauss_seidel)
    s.warnings.push_back(std::string("sweep = \"gauss-seidel\" applies to the exact abstraction only; the ") +
                         abstraction_method_name(s.choice.method) + " mode (" +
                         (gp.abstraction_method == AbstractionMethod::automatic
                              ? std::string("chosen by abstraction.method = \"auto\"")
                              : "abstraction.method = \"" + std::string(abstraction_method_name(s.choice.method)) + "\"") +
                         ") runs Jacobi sweeps");
  dp.extrapolate = options.extrapolate;
  dp.force_policy_evaluation = options.force_policy_evaluation;
  dp.upper_bound = options.upper_bound || options.interval_check;
  if (options.interval_check_rounds > 0) dp.upper_rounds = options.interval_check_rounds;
  dp.policy_steps = options.policy_steps;
  dp.row_cells = slab_row_cells(s.grid.cells);  // the reproducible sums of policy steps (whole axis-0 rows)
  // The memory of this DP (the layers may differ from those of prepare_synthesis). The
  // policy steps are optional: when only their GMRES basis does not fit they are turned
  // off (value iteration and extrapolation alone: more sweeps, the same certificate).
  const std::int64_t limit = memory_limit(options);
  const DpMemoryInput in = dp_memory_input(s, gp.num_layers(), options, true);
  check_dp_memory(s, in, limit);
  const DpMemory m = dp_memory(in);
  double over = dp.policy_steps && m.total() > static_cast<double>(limit) ? 1.0 : 0.0;
  // Every rank must take the same decision (the steps' sums are collective).
  if (options.communicator) options.communicator->max(&over, 1);
  if (over > 0.0) {
    dp.policy_steps = false;
    s.warnings.push_back("policy steps are off: with them the dynamic program needs about " + describe_dp_memory(m) +
                         (s.slab ? " in this process" : "") + ", above the memory limit of " + format_bytes(limit) +
                         (s.slab ? " in at least one process" : "") + "; value iteration runs without them (" +
                         format_bytes(static_cast<std::int64_t>(m.without_policy_steps())) +
                         "; more sweeps, the same certified bound); " + memory_limit_option(m.total()) +
                         " would allow them");
  }
  return dp;
}

// How far below the bound the bound within the horizon may stop (synth/dp/horizon_bound.hpp): the
// verifier's intervals are ~10⁻² wide, so 10⁻⁴ is invisible there and saves most of the sweeps of
// a slowly converging policy (carpark2d_200: 988 sweeps at 10⁻⁶, 695 at 10⁻⁴, both with the 64 of the tail).
double horizon_margin(const Problem& gp) { return std::max(gp.synthesis_tolerance, 1e-4); }

// The DP (distributed over the slabs, or in one process), then the progress optimisation of
// the final synthesis (docs/solver.md, "Steps to acceptance"; the layer search's candidates,
// without the interval check, compare the bounds alone).
void solve_layers_dp(Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options) {
  const Problem& gp = s.grid_problem;
  // The final synthesis (not a layer search's candidate) also states the stored policy's bound
  // within the verifier's horizon, after the policy is final (progress optimisation included).
  const bool final_synthesis = options.upper_bound;
  const std::int64_t horizon = final_synthesis && gp.verify.horizon_bound ? gp.verify.horizon : 0;
  s.horizon = HorizonBound{};
  if (s.slab) {
    // Under mpirun each rank checkpoints its slab (checkpoint_stage.hpp).
    std::optional<CheckpointSession> session;
    RobustDpSettings with = dp;
    if (final_synthesis && !options.checkpoint_dir.empty()) with.checkpoint = session.emplace(s, dp, options).hooks();
    run_distributed_dp(s, with, *options.communicator, horizon, horizon_margin(gp));
  } else if (final_synthesis && !options.checkpoint_dir.empty()) {
    s.dp = solve_checkpointed_dp(s, dp, options);
  } else {
    RobustDpSettings with = dp;
    if (options.dp_hooks) with.checkpoint = options.dp_hooks;
    s.dp = solve_robust_dp(s, s.layers, with);
  }
  s.progress = ProgressSummary{};
  if (gp.progress_slack > 0.0 && final_synthesis && s.dp.num_cells > 0) {
    if (s.slab)
      s.warnings.push_back("synthesis.progress_slack is not applied in a distributed run (mpirun): the stored policy is "
                           "the bound's own; run the synthesis in one process for the progress optimisation");
    else {
      if (!options.checkpoint_dir.empty()) test_stop_point("progress");
      apply_progress_optimisation(s, dp, gp.progress_slack);
    }
  }
  if (horizon > 0 && !s.slab && s.dp.num_cells > 0) s.horizon = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, horizon, horizon_margin(gp));
  if (!s.dp.converged)
    s.warnings.push_back("value iteration stopped at max_iterations = " + std::to_string(dp.max_iterations) +
                         " (residual " + std::to_string(s.dp.residual) + "); the bound is valid but may be loose");
}

}  // namespace

void synthesize_layers(Synthesis& s, const std::vector<LayerSpec>& layers, const SynthesisOptions& options,
                       const LayerSimilarity* similarity) {
  const auto start = Clock::now();
  s.problem.layers = layers;
  s.grid_problem.layers = layers;
  const Problem& gp = s.grid_problem;
  s.successors.clear();
  s.warnings.clear();
  s.delta_overridden = false;
  s.seconds.labels = s.seconds.similarity = s.seconds.dp = 0.0;
  auto t = Clock::now();
  // Distributed: the ε-labels of this rank's slab only (cell_rows).
  const Eigen::MatrixXd outputs = labelled_outputs(s);
  if (s.reduction && !gp.layers.empty() && gp.layers.front().epsilon > s.reduction->cover_epsilon)
    throw Error(s.problem.source_path + ": key 'reduction.cover_epsilon': the relation covers grid layers up to ε = " +
                std::to_string(s.reduction->cover_epsilon) + ", below layer 1's epsilon = " +
                std::to_string(gp.layers.front().epsilon) + "; expected cover_epsilon ≥ layer 1's epsilon");
  s.seconds.labels = since(t);
  t = Clock::now();
  if (similarity) {
    if (similarity != &s.similarity) s.similarity = *similarity;
  } else {
    s.similarity = quantify_layers(similarity_input(gp, s.model, s.grid, s.choice.method));
  }
  s.seconds.similarity = since(t);

  t = Clock::now();
  // The relation's output set C(ε_i S) (a ball of radius ε_i for the ellipsoid; SPEC §15),
  // composed with R_r's with a reduction (ε_i + ε_r for two ellipsoids; SPEC §12).
  for (const auto& layer : gp.layers)
    s.successors.push_back(epsilon_successors(
        s.dfa, outputs,
        composed_output_set(output_set(s.similarity.set, s.model.C, layer.epsilon),
                            s.reduction ? &s.reduction->relation : nullptr, s.reduction ? s.reduction->model.C : s.model.C),
        gp.regions, s.threads));
  s.layers = make_layer_structure(gp, s.model, s.grid, s.dfa);
  s.seconds.labels += since(t);
  s.warnings = s.similarity.warnings;
  set_delta(s);

  t = Clock::now();
  const RobustDpSettings dp = dp_settings(s, options);
  solve_layers_dp(s, dp, options);
  s.seconds.dp = since(t);
  s.seconds.total = s.seconds.preparation + since(start);
}

Synthesis synthesize(const Problem& problem, const SynthesisOptions& options) {
  if (problem.layers.empty())
    throw Error(problem.source_path + ": the problem has no [[layers]] ([layers_auto] chooses them: run the layer "
                "search, synth/search/layer_search.hpp, or `mlsr tune`)");
  Synthesis s = prepare_synthesis(problem, options);
  // With a reduction the grid layers' similarity was quantified in the preparation (it
  // fixes Û); it is that of these same layers.
  synthesize_layers(s, problem.layers, options, s.reduction ? &s.similarity : nullptr);
  return s;
}

}  // namespace mlsr
