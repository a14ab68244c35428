// make_policy_table (synthesis.hpp): everything the policy file holds, from a Synthesis.
#include "synth/pipeline/synthesis.hpp"

#include <algorithm>

#include "common/core/error.hpp"
#include "synth/pipeline/progress_stage.hpp"
#include "mlsr/version.hpp"

namespace mlsr {

namespace {

// The model, the grid and the abstraction method of the table.
void record_model_and_grid(PolicyTable& t, const Synthesis& s) {
  const Problem& p = s.problem;
  t.mlsr_version = version_string;
  t.problem_text = p.source_text;
  t.problem_name = p.name;
  t.A = s.model.A;
  t.B = s.model.B;
  t.C = s.model.C;
  t.Bw = s.model.Bw;
  t.offset = s.model.offset;
  t.noise_std = s.model.noise_std;
  t.frame = s.model.frame;
  t.state_lower = s.grid_problem.state_space.lower;
  t.state_upper = s.grid_problem.state_space.upper;
  t.grid_lower = s.grid.lower;
  t.grid_upper = s.grid.upper;
  t.widths = s.grid.widths;
  t.cells.assign(s.grid.cells.begin(), s.grid.cells.end());
  t.inside = s.grid.inside;
  t.centers = s.grid.centers();
  t.inputs = s.inputs;
  t.abstraction_method = abstraction_method_name(s.choice.method);
  t.separable_threshold = separable_threshold_name(s.choice.separable);
  if (s.choice.method == AbstractionMethod::block) t.abstraction_blocks = blocks_text(s.block().blocks);
}

// The DFA, the layers, their relation (the unit error set S, the interface's K_ij) and δ, r, λ, F.
void record_layers(PolicyTable& t, const Synthesis& s) {
  const Problem& p = s.problem;
  t.dfa = s.dfa;
  t.regions = p.regions;
  const int L = p.num_layers();
  t.epsilon.resize(L);
  for (int i = 0; i < L; ++i) t.epsilon(i) = p.layers[static_cast<size_t>(i)].epsilon;
  t.set = s.similarity.set;
  if (!s.similarity.K.empty()) {  // the interface (SPEC §15); U = [inputs], Û inside U − margin
    for (int i = 0; i < L; ++i)
      for (int j = 0; j < L; ++j) t.K.push_back(s.similarity.K[static_cast<size_t>(i)][static_cast<size_t>(j)]);
    // The grid problem's: with a reduction its actuator box is U_r (u_r = û + K (x_r − x̂) ∈ U_r).
    t.input_margin = s.grid_problem.interface.margin;
    t.input_lower = s.grid_problem.interface.actuator.lower;
    t.input_upper = s.grid_problem.interface.actuator.upper;
  }
  t.delta = s.delta;
  t.r = s.similarity.r;
  t.lambda = s.similarity.lambda;
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) t.F.push_back(s.similarity.F[static_cast<size_t>(i)][static_cast<size_t>(j)]);
  for (int i = 0; i < L; ++i) {
    t.cover.insert(t.cover.end(), s.layers.cell_present[static_cast<size_t>(i)].begin(), s.layers.cell_present[static_cast<size_t>(i)].end());
    t.state_present.insert(t.state_present.end(), s.layers.state_present[static_cast<size_t>(i)].begin(), s.layers.state_present[static_cast<size_t>(i)].end());
  }
}

// The DP's values, choices and solver figures (and the progress optimisation's).
void record_dp(PolicyTable& t, const Synthesis& s) {
  const Problem& p = s.problem;
  t.optimised_switching = p.switching_mode == SwitchingMode::optimal;
  t.value = s.dp.value;
  t.input = s.dp.input;
  t.next_layer = s.dp.next_layer;
  t.iterations = s.dp.iterations;
  t.converged = s.dp.converged;
  t.residual = s.dp.residual;
  t.evaluation_iterations = s.dp.evaluation_iterations;
  t.evaluation_converged = s.dp.evaluation_converged;
  t.evaluation_residual = s.dp.evaluation_residual;
  t.certified = s.dp.certified;
  t.extrapolations_accepted = s.dp.extrapolations_accepted;
  t.extrapolations_rejected = s.dp.extrapolations_rejected;
  t.gap = s.dp.upper_certified ? s.dp.gap : -1.0;
  t.upper_iterations = s.dp.upper_iterations;
  t.policy_steps_accepted = s.dp.policy_steps_accepted;
  t.policy_steps_rejected = s.dp.policy_steps_rejected;
  t.policy_sweeps = s.dp.policy_sweeps;
  if (s.progress.applied) {
    t.progress_slack = s.progress.slack;
    t.progress_drop = std::max(0.0, s.progress.drop);
    t.progress_sweeps = s.progress.sweeps;
    t.progress_evaluation_sweeps = s.progress.evaluation_sweeps;
    t.expected_steps = s.progress.expected_steps;
  }
  if (s.horizon.horizon > 0) {
    t.horizon = s.horizon.horizon;
    t.horizon_sweeps = s.horizon.sweeps;
    t.horizon_value = s.horizon.value;
  }
}

// The per-cell initial bounds (initial_decision), and with the progress optimisation the
// largest drop of an initial bound against the unrestricted bound's.
void record_initial_bounds(PolicyTable& t, const Synthesis& s) {
  const std::int64_t N = s.grid.num_cells;
  t.initial_lower_bound.assign(static_cast<size_t>(N), 0.0);
  t.initial_layer.assign(static_cast<size_t>(N), -1);
  t.initial_dfa_state.assign(static_cast<size_t>(N), -1);
  if (t.horizon > 0) t.initial_horizon_bound.assign(static_cast<size_t>(N), 0.0);
  for (std::int64_t cell = 0; cell < N; ++cell) {
    if (!s.grid.inside[static_cast<size_t>(cell)]) continue;
    const InitialDecision d = initial_decision(t, t.cell_point(cell));
    t.initial_lower_bound[static_cast<size_t>(cell)] = d.lower_bound;
    if (t.horizon > 0) t.initial_horizon_bound[static_cast<size_t>(cell)] = d.horizon_bound;
    t.initial_layer[static_cast<size_t>(cell)] = d.layer;
    t.initial_dfa_state[static_cast<size_t>(cell)] = d.dfa_state;
  }
  if (s.progress.applied) {  // the drop of the headline: the unrestricted bound's initial bounds against these
    PolicyTable unrestricted = t;
    unrestricted.value = s.progress.bound_value;
    for (std::int64_t cell = 0; cell < N; ++cell)
      if (s.grid.inside[static_cast<size_t>(cell)])
        t.progress_initial_drop = std::max(t.progress_initial_drop, initial_decision(unrestricted, unrestricted.cell_point(cell)).lower_bound -
                                                                        t.initial_lower_bound[static_cast<size_t>(cell)]);
  }
}

}  // namespace

PolicyTable make_policy_table(const Synthesis& s) {
  PolicyTable t;
  const Problem& p = s.problem;
  record_model_and_grid(t, s);
  record_layers(t, s);
  record_dp(t, s);
  t.truncation_tolerance = p.truncation_tolerance;
  t.max_truncated_mass = s.max_truncated_mass;
  t.max_truncation_bound = s.max_truncation_bound;
  t.synthesis_seconds = s.seconds.total;
  t.reduction = s.reduction;
  t.verify = p.verify;
  t.initial_state = p.initial_state;
  t.threshold = p.threshold;

  record_initial_bounds(t, s);
  return t;
}

}  // namespace mlsr
