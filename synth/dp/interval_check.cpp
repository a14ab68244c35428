// The interval check of the DP (DpRun::upper_check, dp_run.hpp; docs/solver.md): from a start
// above the certified values, sweeps of the upper operator T̂ until one increases no slot; its
// output U′ is then ≥ the optimal robust value on the abstraction (Knaster–Tarski), reported
// with the gap max(U′ − V). The lower values and the policy are restored afterwards.
#include <algorithm>

#include "synth/dp/active_components.hpp"
#include "synth/dp/dp_run.hpp"

namespace mlsr {
namespace dp {

// The upper bound (interval check, docs/solver.md). A start U_0 above the certified
// values V is built from the convergence so far: with d the last sweep's change and ρ the
// largest recent ratio of sweep changes, the geometric tail is V* − V ≈ d·ρ/(1 − ρ), so
//   U_0 = min(1, V + 4·d⁺/(1 − ρ) + τ·(1 + depth(q)))   (τ the tolerance),
// the depth term for the slots that have converged exactly (d = 0, e.g. bounded
// specifications), where the rounding margin of T̂ must be absorbed by a margin that
// decreases along the DFA's components. Then U_{r+1} = T̂U_r (the upper operator), each
// sweep also being a check: if no slot increased (T̂U_r ≤ U_r), U′ = T̂U_r satisfies
// T̂U′ ≤ U′ (monotonicity), hence T_δU′ ≤ U′, so U′ ≥ the least fixed point of T_δ
// (Knaster–Tarski); U′ is reported. The sweeps smooth U_0's local defects (where d is
// not yet proportional to the slowest mode) until the check passes, up to `upper_rounds`
// sweeps; without a passing check no upper bound is reported. After a policy step the
// start adds the step's move (below), and if that start does not pass, a second start adds
// the expected number of steps φ of the last linearisation. The lower values and the
// policy are restored afterwards.
//
// From U_0 = min(1, V + margin) (V the saved certified values), sweeps of T̂ until one
// increases no slot, at most `rounds`; U′ and the gap are stored when one passes.
void DpRun::upper_sweeps_from(const std::vector<double>& margin, int rounds) {
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (size_t k = 0; k < w.V.size(); ++k) w.V[k] = std::min(1.0, w.saved_V[k] + margin[k]);
  w.upper = true;
  for (int round = 0; round < rounds && !result.upper_certified; ++round) {
    const SweepChange change = sweep(false);
    ++result.upper_iterations;
    result.upper_certified = change.antitone;
  }
  w.upper = false;
}

void DpRun::upper_check() {
  // U_0 = min(1, V + c·d⁺ + τ·(1 + depth)), d the last phase-1 change; U_{r+1} = T̂U_r.
  std::vector<double>& margin = result.upper_value;  // a buffer until U′ is stored
  margin.assign(w.V.size(), 0.0);
  if (ended_by_policy_step) {
    // After a policy step the last change is tiny and has no shape, but the step's own move
    // Δ = V − V_before (V_before: the certified state saved before the step) has the shape of
    // the error it removed. The steps converge about linearly, by q = (the check's change) /
    // (the change when the step was taken) per step, so V* − V ≈ q·Δ: the first start adds
    // 16·q·Δ⁺, at no sweep's cost.
    const double scale = step_taken_at > 0.0 ? upper_step_safety * result.residual / step_taken_at : 0.0;
    for (size_t k = 0; k < w.V.size(); ++k)
      if (w.present[k]) margin[k] = scale * std::max(w.V[k] - w.saved_V[k], 0.0);
  }
  save();
  const double c = 4.0 / (1.0 - std::clamp(rate_estimate(), 0.0, 0.9999));
  const std::vector<int> depth = component_depths(dfa, w.active_states, w.active_index);
  for (size_t k = 0; k < w.V.size(); ++k)
    if (w.present[k])
      margin[k] += c * std::max(w.difference[k], 0.0) + settings.tolerance * (1.0 + depth[k % static_cast<size_t>(w.A)]);
  upper_sweeps_from(margin, settings.upper_rounds);
  if (!result.upper_certified && ended_by_policy_step) upper_sweeps_from_expected_steps(margin);
  result.upper_value.clear();
  if (result.upper_certified) {
    double gap = 0.0;
    for (size_t k = 0; k < w.V.size(); ++k)
      if (w.present[k]) gap = std::max(gap, w.V[k] - w.saved_V[k]);
    global_max(w, &gap, 1);
    result.gap = gap;
    result.upper_value = w.V;  // U′ by workspace slot until the result is written
  }
  restore();
  std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
}

// Where the step's move does not have the error's shape (a slot the step left alone but
// below the fixed point), the second start adds η·φ, φ ≈ the expected number of steps of
// the policy (φ = Aφ + 1 of the last linearisation, solved roughly): then
// T̂(V + ηφ) ≈ V + (T̃V − V) + η(φ − 1) + slack stays below V + ηφ wherever the policy's
// choice is the maximiser; the sweeps smooth the rest. Linearised at the certified
// values and choices (the first start's sweeps replaced both).
void DpRun::upper_sweeps_from_expected_steps(std::vector<double>& margin) {
  restore();
  linearise_at_V();
  std::fill(candidate.begin(), candidate.end(), 0.0);
  unit_rhs = true;
  GmresSettings gs;
  gs.restart = settings.policy_restart;
  gs.max_products = settings.upper_rounds;
  gs.target = 0.25;
  op.threads = w.threads;
  result.upper_iterations += gmres.solve(op, gs, candidate).products;
  unit_rhs = false;
  const double eta = 4.0 * result.residual;
  for (size_t k = 0; k < w.V.size(); ++k)
    if (w.present[k]) margin[k] += eta * std::max(candidate[k], 0.0);
  upper_sweeps_from(margin, settings.upper_rounds);
}

}  // namespace dp
}  // namespace mlsr
