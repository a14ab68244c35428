#include "synth/pipeline/progress_stage.hpp"

#include <algorithm>
#include <chrono>
#include <string>

#include "common/core/error.hpp"
#include "synth/pipeline/synthesis_dp.hpp"

namespace mlsr {
namespace {

// The budget's floors: the steps' improper-loop test needs 64 sweeps, a re-evaluation at least
// its start's check and a few sweeps of value iteration.
constexpr std::int64_t minimum_steps_sweeps = 64, minimum_evaluation_sweeps = 32;

RobustDpResult evaluate_on(const Synthesis& s, const RobustDpSettings& settings, const FixedPolicy& policy) {
  return evaluate_policy(dp_model_of(s), s.layers, s.delta, settings, policy);
}

// Whether the re-evaluation may replace the bound: certified, and nowhere below its start
// V − 2η·S less the DP's tolerance — then its drop is at most 2η·S, what η allows (docs/solver.md).
// A start that needed lowering and a budget that ran out before the values climbed back fail
// this; the reason, or "" when the re-evaluation holds.
std::string reevaluation_fails(const RobustDpResult& bound, const RobustDpResult& ev, const std::vector<double>& start,
                               double tolerance) {
  if (!ev.certified) return "its re-evaluation is not certified";
  double below = 0.0;
  for (size_t k = 0; k < ev.value.size(); ++k)
    if (bound.input[k] >= 0) below = std::max(below, start[k] - ev.value[k]);
  if (below > tolerance)
    return "its re-evaluated value falls " + std::to_string(below) + " below V - 2*slack*steps (a start lowered, " +
           std::to_string(ev.sweeps()) + " sweeps)";
  return "";
}

// s.dp becomes the new policy with its re-evaluated values (the bound); the interval check's upper
// values (of the optimum) stay, so the gap grows by the drop.
void store_progress_policy(Synthesis& s, const ProgressChoice& choice, const RobustDpResult& ev) {
  ProgressSummary& p = s.progress;
  double gap = 0.0;
  for (size_t k = 0; k < ev.value.size(); ++k) {
    if (s.dp.input[k] < 0) continue;  // not a slot of the DP
    p.drop = std::max(p.drop, s.dp.value[k] - ev.value[k]);
    if (s.dp.upper_certified) gap = std::max(gap, s.dp.upper_value[k] - ev.value[k]);
  }
  p.bound_value = s.dp.value;
  p.expected_steps = choice.expected_steps;
  s.dp.value = ev.value;
  s.dp.input = choice.input;
  s.dp.next_layer = choice.next_layer;
  s.dp.certified = ev.certified;
  s.dp.evaluation_iterations = ev.evaluation_iterations;
  s.dp.evaluation_converged = ev.certified || ev.evaluation_converged;
  s.dp.evaluation_residual = ev.evaluation_residual;
  if (s.dp.upper_certified) s.dp.gap = gap;
}

}  // namespace

ProgressChoice progress_policy_on(const Synthesis& s, const ProgressSettings& settings) {
  return progress_policy(dp_model_of(s), s.layers, s.grid.inside, s.dp, settings);
}

void apply_progress_optimisation(Synthesis& s, const RobustDpSettings& dp, double slack) {
  ensure(!s.slab, "the progress optimisation runs in one process");
  const auto start_time = std::chrono::steady_clock::now();
  ProgressSettings ps;
  ps.slack = slack;
  ps.threads = s.threads;
  // The steps follow the cell centres' own labels (ε = 0): the nominal run, which the real one
  // follows within ε (docs/solver.md); the worst case over Q⁺_εj counts the label ambiguity at
  // every region's border as delay.
  const Eigen::MatrixXd outputs = s.grid.centers() * s.model.C.transpose();
  const EpsilonSuccessors nominal = epsilon_successors(s.dfa, outputs, 0.0, s.grid_problem.regions, s.threads);
  ps.step_labels = &nominal;
  // The extra DP's budget is the bound's own sweeps B (issue #28): the steps at most ⌈B/2⌉, the
  // re-evaluation what they left; floors for tiny problems, whose B is a chain's length.
  const std::int64_t bound_sweeps = s.dp.sweeps();
  ps.max_sweeps = std::max<std::int64_t>(minimum_steps_sweeps, (bound_sweeps + 1) / 2);
  // Relative: the choices settle long before the steps' last digits (docs/solver.md, measured).
  ps.tolerance = 1e-3;
  const ProgressChoice choice = progress_policy_on(s, ps);
  const std::vector<double> start = progress_evaluation_start(s.dp, choice, slack);
  RobustDpSettings evaluation = dp;
  evaluation.upper_bound = false;
  evaluation.force_policy_evaluation = false;
  // The start lies within ~2ηS of the fixed point: at the DP's tolerance τ its first sweeps
  // already count as converged, about τ/(1 − ρ) below the fixed point, before the DP's test finds
  // a policy step worth it. So τ/10 and policy steps whenever they can run (car park, ρ ≈ 0.99,
  // η = 1e-6: 44 sweeps and a drop of 6.9e-5 before, 19 and 1.6e-5 now; docs/solver.md).
  evaluation.tolerance = dp.tolerance / 10.0;
  evaluation.policy_min_remaining = 0;
  evaluation.max_iterations =
      std::min(dp.max_iterations, std::max<std::int64_t>(minimum_evaluation_sweeps, bound_sweeps - choice.sweeps));
  const RobustDpResult ev = evaluate_on(s, evaluation, FixedPolicy{&choice.input, &choice.next_layer, &start});
  ProgressSummary& p = s.progress;
  p = ProgressSummary{};
  p.slack = slack;
  p.sweeps = choice.sweeps;
  p.evaluation_sweeps = ev.sweeps();
  p.evaluation_certified = ev.certified;
  p.evaluation_converged = ev.converged || ev.evaluation_converged;
  p.changed_slots = choice.changed_slots;
  p.undecided_slots = choice.undecided_slots;
  const std::string failure = reevaluation_fails(s.dp, ev, start, dp.tolerance);
  p.applied = failure.empty();
  if (p.applied) store_progress_policy(s, choice, ev);
  p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  if (!p.applied)
    s.warnings.push_back("synthesis.progress_slack is not applied: " + failure + "; the stored policy and bound are the DP's own");
  else if (!p.evaluation_converged)
    s.warnings.push_back("the progress policy's re-evaluation stopped at its budget: its bound is valid but may be loose");
  if (!choice.converged)
    s.warnings.push_back("the expected steps did not settle in " + std::to_string(choice.sweeps) + " sweeps; " +
                         std::to_string(choice.undecided_slots) + " slots keep the bound's policy");
}

}  // namespace mlsr
