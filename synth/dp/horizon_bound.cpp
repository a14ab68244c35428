#include "synth/dp/horizon_bound.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <variant>

#include "common/core/error.hpp"
#include "common/logic/decision_depth.hpp"

namespace mlsr {
namespace {

// The sweeps of the stored policy alone, Jacobi (one sweep is one step; a Gauss–Seidel sweep may
// be several), with the controller's layer after each step, at most `sweeps`; converged only at a
// fixed point (a sweep that changed nothing).
RobustDpSettings policy_sweeps(const RobustDpSettings& dp_settings, std::int64_t sweeps) {
  RobustDpSettings settings = dp_settings;
  settings.extrapolate = false;
  settings.policy_steps = false;
  settings.upper_bound = false;
  settings.force_policy_evaluation = false;
  settings.gauss_seidel = false;
  settings.max_iterations = sweeps;
  settings.tolerance = std::numeric_limits<double>::denorm_min();
  return settings;
}

// The tail's attempt: a policy that decides fast has a small bound after a few dozen sweeps, one
// that decides slowly but steadily once its decay rate has settled (undecided_tail.cpp); the
// tail stops when its bound stalls, and it never costs more than a quarter of the direct sweeps.
std::int64_t tail_sweeps(std::int64_t horizon) { return std::min(horizon, std::max<std::int64_t>(64, horizon / 4)); }

}  // namespace

HorizonBound horizon_bound(const DpModel& m, const LayerStructure& layers, const RobustDpResult& dp,
                           const RobustDpSettings& dp_settings, std::int64_t horizon, double margin) {
  ensure(horizon >= 1, "a horizon of at least one step");
  const auto start = std::chrono::steady_clock::now();
  HorizonBound h;
  h.horizon = horizon;
  // 0. A formula that decides every run within d ≤ H steps (no cycle among the DFA's active
  // states, e.g. G[0,6]): u_d = 0 for any policy, so the bound within H is V itself, exactly.
  // (Computing u would cost d sweeps to find the 0 that the DFA's shape already proves.)
  if (const std::optional<int> depth = decision_depth(*m.dfa); depth && *depth <= horizon) {
    h.exact = true;
    h.value = dp.value;
    h.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return h;
  }
  const auto* block = std::get_if<BlockAbstraction>(m.abstraction);
  const double work_before = block ? block->multiply_adds_done() : 0.0;
  // 1. u_k, until its certified tail reaches the margin or stalls.
  RobustDpSettings settings = policy_sweeps(dp_settings, tail_sweeps(horizon));
  settings.undecided = true;
  settings.tail_margin = margin;
  settings.tail_horizon = horizon;
  const std::vector<double> ones(dp.value.size(), 1.0);  // u_0 = 1 at every present slot
  const Eigen::MatrixXd no_cost = Eigen::MatrixXd::Zero(m.delta->rows(), m.delta->cols());
  const RobustDpResult u = evaluate_policy(m, layers, no_cost, settings, FixedPolicy{&dp.input, &dp.next_layer, &ones, &dp.value});
  h.sweeps = u.iterations;
  h.exact = u.iterations >= horizon || u.residual == 0.0;
  h.largest_undecided = u.largest_value;
  const double factor = h.exact ? 1.0 : u.tail_factor;
  h.tail_factor = factor;
  h.value = dp.value;  // 1 at accepting states, 0 where no layer exists
  for (size_t k = 0; k < h.value.size(); ++k)
    if (dp.input[k] >= 0) h.value[k] = std::clamp(dp.value[k] - u.value[k] * factor, 0.0, dp.value[k]);
  // 2. A slow policy (the tail did not reach the margin, nor certified a decay: f > 1/2, or f = 1
  // when u_H itself was computed): its
  // value within H steps itself, by H sweeps from 0 (every iterate from 0 is a bound within that
  // many steps), where higher. Where the tail has settled on a decay rate (f ≤ 1/2), f·u is
  // close to the true u_H, and V_H could only add the part of u_H that would fail anyway (on
  // syscore_package_delivery_bilayer 1.2·10⁻⁴ at x0 for 1,000 sweeps): not run.
  if (factor * u.largest_value > margin && factor > 0.5) {
    RobustDpSettings direct = policy_sweeps(dp_settings, horizon);
    direct.stop_values = &dp.value;  // within the margin of V everywhere: no need to go on
    direct.stop_margin = margin;
    const RobustDpResult v = evaluate_policy(m, layers, *m.delta, direct, FixedPolicy{&dp.input, &dp.next_layer, nullptr, &dp.value});
    ensure(v.certified && v.evaluation_iterations == 0, "the sweeps from 0 rise");
    h.sweeps += v.iterations;
    h.direct = true;
    for (size_t k = 0; k < h.value.size(); ++k)
      if (dp.input[k] >= 0) h.value[k] = std::clamp(std::max(h.value[k], v.value[k]), 0.0, dp.value[k]);
  }
  if (block) h.block_multiply_adds = block->multiply_adds_done() - work_before;
  h.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return h;
}

}  // namespace mlsr
