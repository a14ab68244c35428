// Phase 1 of the DP (DpRun::value_iteration, dp_run.hpp; docs/solver.md): value iteration from
// V ≡ 0 with extrapolation steps and policy steps (policy_steps.cpp), each a candidate kept only
// when the next sweep is monotone, and the stopping rules (tolerance, the undecided
// probability's tail margin, settings.stop_values).
#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>

#include "synth/dp/dp_run.hpp"

namespace mlsr {
namespace dp {
namespace {

// Extrapolation of a monotone, geometrically converging iteration (docs/solver.md):
// with the last two changes d₂ (this sweep) and d₁ (the one before), slot by slot
// r = min(d₂/d₁, ρ) (ρ the sup-norm ratio, < 1) and V += θ·r/(1 − r)·d₂ (Aitken's
// geometric tail, damped by θ < 1), clipped to 1. The next sweep is its check.
void extrapolate(Workspace& w, double rho, double theta) {
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (size_t k = 0; k < w.V.size(); ++k) {
    const double d2 = w.difference[k], d1 = w.previous_difference[k];
    if (!(d2 > 0.0 && d1 > 0.0)) continue;
    const double r = std::min(d2 / d1, rho);
    w.V[k] = std::min(1.0, w.V[k] + theta * r / (1.0 - r) * d2);
  }
}

}  // namespace

// settings.stop_values: every present slot within settings.stop_margin of its target (reduced
// over the threads and ranks as a maximum, so the same on every count).
bool DpRun::reached_stop_values() {
  if (!settings.stop_values) return false;
  double short_of = 0.0;
  const auto n = static_cast<std::int64_t>(w.V.size());
#pragma omp parallel for reduction(max : short_of) schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t k = 0; k < n; ++k)
    if (w.present[static_cast<size_t>(k)]) short_of = std::max(short_of, stop_target[static_cast<size_t>(k)] - w.V[static_cast<size_t>(k)]);
  global_max(w, &short_of, 1);
  return short_of <= settings.stop_margin;
}

// The largest present value (reduced over the threads and ranks).
double DpRun::largest_value() {
  double largest = 0.0;
  const auto n = static_cast<std::int64_t>(w.V.size());
#pragma omp parallel for reduction(max : largest) schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t k = 0; k < n; ++k)
    if (w.present[static_cast<size_t>(k)]) largest = std::max(largest, w.V[static_cast<size_t>(k)]);
  global_max(w, &largest, 1);
  return largest;
}

// Phase 1: value iteration from V ≡ 0 with extrapolation and policy steps that are kept
// only when the next sweep is monotone. Returns `certified`: the current values and choices
// came out of a monotone sweep (V ≤ T̃^μ(V) up to the certificate of docs/solver.md).
bool DpRun::value_iteration() {
  const auto phase_start = Clock::now();
  auto last_report = phase_start;
  IterationState s;
  s.theta = settings.extrapolation_damping;
  if (checkpoint && checkpoint->resume) resume_from(*checkpoint->resume, s);
  defer_stop = checkpoint && checkpoint->write;
  while (result.iterations < settings.max_iterations) {
    if (s.checking == Pending::none) checkpoint_boundary(s);
    const SweepChange change = sweep(false);
    ++result.iterations;
    report("value iteration", result.iterations, change.change, phase_start, last_report);
    if (s.policy_wait > 0) --s.policy_wait;
    if (!settle_pending_check(s, change)) continue;
    s.certified = change.monotone;
    result.residual = change.change;
    if (change.change < settings.tolerance || reached_tail_margin() || (s.certified && reached_stop_values())) {
      result.converged = true;
      break;
    }
    const double ratio = s.previous_change > 0.0 ? change.change / s.previous_change : -1.0;
    if (s.certified && ratio > 0.0) ratios[ratio_count++ % recent] = ratio;
    s.previous_change = change.change;
    if (try_policy_step(s, change)) continue;
    if (settings.extrapolate && s.certified && s.plain >= 2 && ratio > 0.0 && ratio < 1.0 && s.previous_ratio > 0.0 &&
        std::abs(ratio - s.previous_ratio) <= settings.extrapolation_ratio_spread * (1.0 - ratio) &&
        result.iterations < settings.max_iterations) {
      save();
      extrapolate(w, ratio, s.theta);
      s.checking = Pending::extrapolation;
    }
    s.previous_ratio = ratio;
  }
  // Every extrapolation and policy step is taken with a sweep left for its check (the
  // conditions above; a policy step's GMRES products stay within its budget), and the loop
  // stops only after a check is settled: no candidate is pending, so V and the choices are
  // those of the last certified sweep.
  assert(s.checking == Pending::none);
  // The end of phase 1 when due (or stopped): a stop in the interval check, phase 2 or the stages
  // after the DP then resumes from here.
  checkpoint_boundary(s, DpCheckpointPhase::after_value_iteration);
  defer_stop = false;
  if (settings.progress && result.policy_steps_accepted + result.policy_steps_rejected > 0)
    std::fprintf(stderr, "mlsr: policy steps: %lld kept, %lld refused, %lld of the %lld sweeps\n",
                 static_cast<long long>(result.policy_steps_accepted), static_cast<long long>(result.policy_steps_rejected),
                 static_cast<long long>(result.policy_sweeps), static_cast<long long>(result.iterations));
  return s.certified;
}

// The sweep `change` just made decides the pending extrapolation or policy step (kept when
// it was monotone, else the certified state is restored); without one it is a plain sweep.
// False when a candidate was refused (the iteration goes on from the restored state).
bool DpRun::settle_pending_check(IterationState& s, const SweepChange& change) {
  if (s.checking == Pending::none) {
    ++s.plain;
    ended_by_policy_step = false;
    if (change.monotone) {
      s.run[s.run_count % IterationState::run_window] = change.change;
      ++s.run_count;
    } else {
      s.run_count = 0;
    }
    return true;
  }
  const bool extrapolation = s.checking == Pending::extrapolation;
  s.checking = Pending::none;
  s.plain = 0;
  s.previous_change = s.previous_ratio = -1.0;
  s.run_count = 0;
  if (!change.monotone) {
    restore();
    if (extrapolation) {
      // T̃(V_ext) fell below V_ext somewhere: V_ext is not certified; back to the
      // last certified values, with a smaller step next time.
      ++result.extrapolations_rejected;
      s.theta *= 0.5;
    } else {
      // The candidate is not below T̃ of itself somewhere (a selector flipped, the solve
      // was not accurate enough, or the margin was too small): back to the certified state,
      // and more value iteration before the next try.
      ++result.policy_steps_rejected;
      s.policy_wait = s.policy_backoff;
      s.policy_backoff *= 2;
    }
    return false;
  }
  if (extrapolation) {
    ++result.extrapolations_accepted;
    s.theta = std::min(settings.extrapolation_damping, 2.0 * s.theta);
  } else {
    ++result.policy_steps_accepted;
    ended_by_policy_step = true;
  }
  return true;
}

// A policy step costs tens of sweeps (and a longer interval check): it is taken when value
// iteration would still need more than policy_min_remaining sweeps at the recent rate ρ
// of the last plain sweeps (log(τ/change)/log ρ), and again right after a kept one.
// True when a step replaced V (its check is pending).
bool DpRun::try_policy_step(IterationState& s, const SweepChange& change) {
  constexpr int run_window = IterationState::run_window;
  bool slow = false;
  if (s.run_count >= run_window) {
    const double first = s.run[(s.run_count - run_window) % run_window], last = s.run[(s.run_count - 1) % run_window];
    const double rho = first > 0.0 ? std::pow(last / first, 1.0 / (run_window - 1)) : 0.0;
    slow = rho >= 1.0 || (rho > 0.0 && std::log(settings.tolerance / last) / std::log(rho) >
                                           static_cast<double>(settings.policy_min_remaining));
  }
  if (policy_steps && s.certified && s.policy_wait == 0 && change.change < settings.policy_start &&
      (ended_by_policy_step || slow) &&
      result.iterations + 2 < settings.max_iterations) {
    save();
    if (policy_step(change.change)) {
      s.checking = Pending::policy;
      s.previous_ratio = -1.0;
      return true;
    }
    restore();
  }
  return false;
}

}  // namespace dp
}  // namespace mlsr
