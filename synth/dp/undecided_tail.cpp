// The tail of the undecided probability (RobustDpSettings::undecided; synth/dp/horizon_bound.hpp):
// after n sweeps, a factor f with u_H ≤ f · ũ_n at every slot, and the stopping rule on it.
//
// ũ_n = G̃^n(1) is computed with every expectation rounded up, so u_n ≤ ũ_n (G monotone, G ≤ G̃).
// G is monotone and positively homogeneous. If ũ_n ≤ β ũ_{n−m} slot by slot (β the largest
// ratio) then G^m(ũ_n) ≤ G^m(β ũ_{n−m}) = β G^m(ũ_{n−m}) ≤ β ũ_n, so the decay seen over the last
// m sweeps certifies itself: G^{m·t}(ũ_n) ≤ β^t ũ_n. With ũ non-increasing (the lag-1 ratio
// ≤ 1, so G(ũ_n) ≤ ũ_n) the remainder of H − n = m·t + r costs nothing, and
//   u_H = G^{H−n}(u_n) ≤ G^{H−n}(ũ_n) ≤ β_m^⌊(H−n)/m⌋ ũ_n      for every lag m ≤ n.
// Three lags are tried: m = 1 (the asymptotic rate, exact for a geometric decay: a policy that
// decides slowly but steadily gets u_H ≤ β^(H−n) ũ_n after the transient instead of H sweeps),
// m = n (ũ_0 = 1: the rule u_H ≤ ũ_n · ρ^(⌊H/n⌋−1), ρ = max ũ_n, of a tail that has to wait for
// its travel time) and m = n − p, p the last power of two below n (a stored copy; between the
// two). f = the smallest of their factors and 1 (u_H ≤ u_n ≤ ũ_n always). β is rounded up before
// the power and f after it. Every reduction is a maximum over the threads and the ranks (the
// same f on every count).
#include <algorithm>
#include <cmath>
#include <limits>

#include "synth/dp/dp_run.hpp"

namespace mlsr {
namespace dp {
namespace {

constexpr double infinity = std::numeric_limits<double>::infinity();

// β rounded up for the quotient's rounding (a / b ≤ fl(a / b) · (1 + 2⁻⁵³)).
double ratio_up(double r) { return r * (1.0 + 0x1p-50); }

// β^t, rounded up for pow's error; 1 when β ≥ 1 or nothing is left to certify.
double power_up(double beta, std::int64_t t) {
  if (!(beta < 1.0) || t <= 0) return 1.0;
  return std::min(1.0, std::pow(ratio_up(beta), static_cast<double>(t)) * (1.0 + 0x1p-40));
}

// The stalled rule (DpRun::tail_stall_window = 32): after 64 sweeps, a bound that gained less
// than 1 % over the last 32 sweeps.

}  // namespace

// The largest ratio of the current values over `older` (0/0 counts 0, a rise from 0 counts +∞),
// for lag 1 (V_next, the values before the last sweep) and for the stored copy, and max ũ_n.
void DpRun::tail_ratios(double out[3]) {
  double lag1 = 0.0, lagp = 0.0, largest = 0.0;
  const bool copy = !tail_copy.empty();
  const auto n = static_cast<std::int64_t>(w.V.size());
#pragma omp parallel for reduction(max : lag1, lagp, largest) schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t k = 0; k < n; ++k) {
    const auto s = static_cast<size_t>(k);
    if (!w.present[s]) continue;
    const double now = w.V[s];
    largest = std::max(largest, now);
    if (now <= 0.0) continue;
    const double before = w.V_next[s];
    lag1 = std::max(lag1, before > 0.0 ? now / before : infinity);
    if (copy) lagp = std::max(lagp, tail_copy[s] > 0.0 ? now / tail_copy[s] : infinity);
  }
  out[0] = lag1;
  out[1] = lagp;
  out[2] = largest;
  global_max(w, out, 3);
}

// settings.undecided with tail_margin > 0: the factor f of the values after this sweep
// (result.tail_factor) and whether f · max ũ_n ≤ tail_margin, or the bound has stalled.
bool DpRun::reached_tail_margin() {
  if (!w.undecided) return false;
  const std::int64_t n = result.iterations, left = std::max<std::int64_t>(settings.tail_horizon - n, 0);
  double r[3];
  tail_ratios(r);
  const double lag1 = r[0], lagp = r[1], largest = r[2];
  double factor = 1.0;
  if (lag1 <= 1.0) {  // ũ non-increasing: every lag's rule holds
    factor = std::min(factor, power_up(lag1, left));
    factor = std::min(factor, power_up(largest, left / n));  // lag n: ũ_0 = 1
    if (!tail_copy.empty()) factor = std::min(factor, power_up(lagp, left / (n - tail_copy_at)));
  }
  result.tail_factor = factor;
  result.largest_value = largest;
  // The copy for the lag n − p is taken at every power of two.
  if ((n & (n - 1)) == 0 && n < settings.tail_horizon) {
    tail_copy = w.V;  // same size after the first time: no allocation
    tail_copy_at = n;
  }
  const double bound = factor * largest;
  tail_bounds[static_cast<size_t>(n % (tail_stall_window + 1))] = bound;
  if (!(settings.tail_margin > 0.0)) return false;
  if (bound <= settings.tail_margin) return true;
  return n >= 2 * tail_stall_window && bound > 0.99 * tail_bounds[static_cast<size_t>((n - tail_stall_window) % (tail_stall_window + 1))];
}

}  // namespace dp
}  // namespace mlsr
