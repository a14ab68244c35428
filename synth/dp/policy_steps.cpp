// Policy steps of the DP (DpRun's linear evaluation, dp_run.hpp; docs/solver.md): the current
// policy's linear evaluation with its selectors fixed, solved by restarted GMRES
// (synth/dp/gmres.hpp) whose products are policy-only sweeps; the candidate it gives is
// checked by value_iteration's next sweep. The interval check's second start uses the same
// operator (interval_check.cpp).
#include <algorithm>
#include <cmath>

#include "synth/dp/dp_run.hpp"

namespace mlsr {
namespace dp {

// Policy steps (docs/solver.md). At a certified point V with choices μ (greedy for the
// values before the last sweep), the policy's linear evaluation with the selectors of V
// fixed: x = A x + b, (A x)(s) = Σ_x̂' P(x̂'|x̂, û_s)·x(sel(x̂', j_s, q_s)) and
// b(s) = Σ P·[sel is the constant 1] − c(s) − κ, both 0 at the frozen slots. Restarted
// GMRES (synth/dp/gmres.hpp) solves it from x = V, each product one policy-only sweep
// (counted); the candidate min(1, max(0, x)) replaces V, and the next full sweep is its
// check (kept if monotone, else the saved certified state comes back). Sums go per
// axis-0 row, rows ascending (sum_rows when distributed), so that every decision is
// the same for every thread and process count.
//
// y ← the linear part applied to x (affine: with b), by one policy-only sweep.
void DpRun::linear_sweep(const std::vector<double>& x, std::vector<double>& y, bool affine) {
  w.linear = true;
  w.affine = affine;
  w.margin = step_margin;
  fill_selected(w, x);
  sweep(true);  // V_next ← the linear part; then V ↔ V_next
  std::swap(y, w.V);
  w.linear = w.affine = false;
}

// The GMRES operator of policy steps: products, residuals, row-ordered dot products and
// sup norms over the workspace slots (reduced over the ranks).
void DpRun::set_up_linear_operator() {
  // Passes over the vectors are short next to a sweep: threaded only from 64 × the sweep's threshold.
  op.min_parallel = 64 * w.min_parallel_cells * w.L * w.A;
  op.apply = [this](const std::vector<double>& v, std::vector<double>& y) { linear_sweep(v, y, false); };
  op.residual = [this](const std::vector<double>& x, std::vector<double>& r) {
    w.unit = unit_rhs;
    linear_sweep(x, r, !unit_rhs);
    w.unit = false;
    const auto n = static_cast<std::int64_t>(r.size());
#pragma omp parallel for schedule(static) num_threads(w.threads) if (n >= op.min_parallel)
    for (std::int64_t k = 0; k < n; ++k) r[static_cast<size_t>(k)] -= x[static_cast<size_t>(k)];
  };
  op.dots = [this](const std::vector<double>* const* vectors, int count, const std::vector<double>& v,
                   double* out) { row_ordered_dots(vectors, count, v, out); };
  op.sup_norm = [this](const std::vector<double>& v) {
    double m = 0.0;
    const auto n = static_cast<std::int64_t>(v.size());
#pragma omp parallel for reduction(max : m) schedule(static) num_threads(w.threads) if (n >= op.min_parallel)
    for (std::int64_t k = 0; k < n; ++k) m = std::max(m, std::abs(v[static_cast<size_t>(k)]));
    global_max(w, &m, 1);
    return m;
  };
}

// out[i] = vectors[i] · v, summed per axis-0 row and then over the rows in ascending order.
void DpRun::row_ordered_dots(const std::vector<double>* const* vectors, int count, const std::vector<double>& v,
                      double* out) {
  if (row_partials.size() < static_cast<size_t>(rows * count)) row_partials.resize(static_cast<size_t>(rows * count));
  const std::int64_t per_row = row_cells * w.L * w.A;
#pragma omp parallel for schedule(static) num_threads(w.threads) if (w.N >= w.min_parallel_cells)
  for (std::int64_t row = 0; row < rows; ++row) {
    for (int i = 0; i < count; ++i) {
      const std::vector<double>& a = *vectors[i];
      double sum = 0.0;
      for (std::int64_t k = row * per_row; k < (row + 1) * per_row; ++k) sum += a[static_cast<size_t>(k)] * v[static_cast<size_t>(k)];
      row_partials[static_cast<size_t>(row * count + i)] = sum;
    }
  }
  if (comm) {
    comm->sum_rows(row_partials.data(), rows, count, out);
    return;
  }
  for (int i = 0; i < count; ++i) out[i] = 0.0;
  for (std::int64_t row = 0; row < rows; ++row)
    for (int i = 0; i < count; ++i) out[i] += row_partials[static_cast<size_t>(row * count + i)];
}

// Fixes the selectors of V and the inputs the current choices use (the same on every rank).
void DpRun::linearise_at_V() {
  build_selectors(w, dfa, successors);
  std::fill(w.input_used.begin(), w.input_used.end(), std::uint8_t{0});
  for (size_t k = 0; k < w.present.size(); ++k)
    if (w.present[k] && w.choice_input[k] >= 0) w.input_used[static_cast<size_t>(w.choice_input[k])] = 1;
  share_used_inputs(w);
}

// Replaces V by a candidate (the caller saved the certified state); false when the budget
// left no room for it (V is then the saved state again).
bool DpRun::policy_step(double last_change) {
  step_taken_at = last_change;
  const std::int64_t budget = std::min(settings.policy_max_sweeps, settings.max_iterations - result.iterations - 1);
  if (budget < 2) return false;
  linearise_at_V();
  candidate = w.V;
  GmresSettings gs;
  gs.restart = settings.policy_restart;
  gs.max_products = budget;
  // Early steps need not be exact (an inexact Newton step): the margin, and with it the
  // residual the solve must reach, is a fraction of the last sweep's change.
  // Once that fraction is below the tolerance the step is solved to κ: a check sweep can then
  // only stop the iteration (change < tolerance) after a step solved to κ, whose bias
  // (≈ κ × the expected number of steps) is negligible.
  const double inexact = settings.policy_forcing * last_change;
  step_margin = kappa < 0.0 || inexact < settings.tolerance ? kappa : std::max(kappa, inexact);
  gs.target = 0.5 * std::abs(step_margin);
  op.threads = w.threads;
  const GmresResult solved = gmres.solve(op, gs, candidate);
  result.iterations += solved.products;
  result.policy_sweeps += solved.products;
  const auto n = static_cast<std::int64_t>(candidate.size());
#pragma omp parallel for schedule(static) num_threads(w.threads) if (n >= op.min_parallel)
  for (std::int64_t k = 0; k < n; ++k)
    w.V[static_cast<size_t>(k)] = w.present[static_cast<size_t>(k)] ? std::clamp(candidate[static_cast<size_t>(k)], 0.0, 1.0) : 0.0;
  std::fill(w.V_next.begin(), w.V_next.end(), 0.0);
  return true;
}

}  // namespace dp
}  // namespace mlsr
