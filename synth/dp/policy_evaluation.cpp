// The evaluation of a stored policy (dp_run.hpp): loading a fixed policy and its start
// (evaluate_robust_policy), the lowering of that start until a sweep from it is monotone
// (DpRun::certify_start), and phase 2 — the stored policy evaluated from V ≡ 0 when phase 1
// did not end certified (DpRun::policy_evaluation; docs/solver.md).
#include <algorithm>

#include "common/core/error.hpp"
#include "synth/dp/dp_run.hpp"

namespace mlsr {
namespace dp {

// Loads a fixed policy and its start values into the workspace (evaluate_robust_policy).
void load_fixed_policy(Workspace& w, const FixedPolicy& policy) {
  const auto total = static_cast<size_t>(w.L) * static_cast<size_t>(w.Q) * static_cast<size_t>(w.N);
  ensure(policy.input && policy.next_layer && policy.input->size() == total && policy.next_layer->size() == total &&
             (!policy.start || policy.start->size() == total),
         "a fixed policy has L × Q × cells entries");
  ensure(!policy.controller_values || policy.controller_values->size() == total,
         "the controller's values have L × Q × cells entries");
  w.fixed = true;
  w.input_used.assign(static_cast<size_t>(w.M), 0);
  for (std::int64_t cell = 0; cell < w.N; ++cell)
    for (int i = 0; i < w.L; ++i)
      for (int a = 0; a < w.A; ++a) {
        const auto slot = static_cast<size_t>(w.at(cell, i, a));
        if (!w.present[slot]) continue;
        const auto k = static_cast<size_t>((static_cast<std::int64_t>(i) * w.Q + w.active_states[static_cast<size_t>(a)]) * w.N + cell);
        const std::int32_t u = (*policy.input)[k], j = (*policy.next_layer)[k];
        ensure(u >= 0 && u < w.M && j >= 0 && j < w.L, "a fixed policy chooses an input and a layer at every slot");
        w.choice_input[slot] = u;
        w.choice_layer[slot] = j;
        w.input_used[static_cast<size_t>(u)] = 1;
        if (policy.start) w.V[slot] = std::clamp((*policy.start)[k], 0.0, 1.0);
      }
  share_used_inputs(w);
  if (!policy.controller_values) return;
  // The controller's layer after a step, from the values it runs by (common/files/best_layer.hpp).
  w.controller_layer = controller_layers(w, *policy.controller_values);
}

// Fallback phase 2 (not reached when phase 1 ends with a monotone sweep): evaluation
// of the stored stationary policy alone from V ≡ 0, monotone from below.
void DpRun::policy_evaluation() {
  std::fill(w.V.begin(), w.V.end(), 0.0);
  std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
  const auto phase_start = Clock::now();
  auto last_report = phase_start;
  while (result.evaluation_iterations < settings.max_iterations) {
    const SweepChange change = sweep(true);
    ++result.evaluation_iterations;
    result.evaluation_residual = change.change;
    report("policy evaluation", result.evaluation_iterations, change.change, phase_start, last_report);
    if (change.change < settings.tolerance) {
      result.evaluation_converged = true;
      break;
    }
  }
}

// A fixed policy's start (evaluate_robust_policy) certifies the sweeps after it only if it lies
// below T̃^μ of itself: a check sweep from it; where a slot decreased, the start there is lowered
// to the sweep's value (rounds 1–8) or to 0 (later rounds: a zero satisfies the check, and the
// lowering spreads to the slots that lean on it), and the check repeats; after 64 rounds the
// start is V ≡ 0, which always passes. The passing check is an ordinary monotone sweep.
void DpRun::certify_start() {
  std::vector<double> lowered = w.V;
  for (int round = 0; result.iterations < settings.max_iterations; ++round) {
    if (round == 64) std::fill(lowered.begin(), lowered.end(), 0.0);
    w.V = lowered;
    const SweepChange change = sweep(false);
    ++result.iterations;
    if (change.monotone) return;
    for (size_t k = 0; k < lowered.size(); ++k)
      if (w.present[k] && w.difference[k] < 0.0) lowered[k] = round < 8 ? w.V[k] : 0.0;
  }
  std::fill(w.V.begin(), w.V.end(), 0.0);  // no sweep left: 0, below T̃^μ(0)
}

}  // namespace dp
}  // namespace mlsr
