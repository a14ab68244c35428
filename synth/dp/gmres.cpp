#include "synth/dp/gmres.hpp"

#include <algorithm>
#include <cmath>

#include "common/core/error.hpp"

namespace mlsr {
namespace {

// y ← y + Σ_i a_i·x_i (i ascending), in one pass: per element the same additions as
// the axpys one after another, with one thread team instead of one per vector.
void add_combination(const std::vector<std::vector<double>>& x, const double* a, int count, std::vector<double>& y,
                     const GmresOperator& op) {
  const auto n = static_cast<std::int64_t>(y.size());
#pragma omp parallel for schedule(static) num_threads(op.threads) if (n >= op.min_parallel)
  for (std::int64_t k = 0; k < n; ++k) {
    double v = y[static_cast<size_t>(k)];
    for (int i = 0; i < count; ++i) v += a[i] * x[static_cast<size_t>(i)][static_cast<size_t>(k)];
    y[static_cast<size_t>(k)] = v;
  }
}

void scaled_copy(double a, const std::vector<double>& x, std::vector<double>& y, const GmresOperator& op) {
  const auto n = static_cast<std::int64_t>(y.size());
#pragma omp parallel for schedule(static) num_threads(op.threads) if (n >= op.min_parallel)
  for (std::int64_t k = 0; k < n; ++k) y[static_cast<size_t>(k)] = a * x[static_cast<size_t>(k)];
}

}  // namespace

GmresResult Gmres::solve(const GmresOperator& op, const GmresSettings& settings, std::vector<double>& x) {
  ensure(settings.restart >= 1, "GMRES: restart ≥ 1");
  const int m = settings.restart;
  const size_t n = x.size();
  if (basis_.size() != static_cast<size_t>(m + 1) || (!basis_.empty() && basis_[0].size() != n)) {
    basis_.assign(static_cast<size_t>(m + 1), std::vector<double>(n, 0.0));
    w_.assign(n, 0.0);
    hessenberg_.assign(static_cast<size_t>((m + 1) * m), 0.0);
    cosines_.assign(static_cast<size_t>(m), 0.0);
    sines_.assign(static_cast<size_t>(m), 0.0);
    g_.assign(static_cast<size_t>(m + 1), 0.0);
    y_.assign(static_cast<size_t>(m), 0.0);
    h_.assign(static_cast<size_t>(m + 1), 0.0);
    h2_.assign(static_cast<size_t>(m + 1), 0.0);
    pointers_.assign(static_cast<size_t>(m + 1), nullptr);
    for (int i = 0; i <= m; ++i) pointers_[static_cast<size_t>(i)] = &basis_[static_cast<size_t>(i)];
  }
  auto H = [&](int i, int j) -> double& { return hessenberg_[static_cast<size_t>(i + j * (m + 1))]; };
  GmresResult result;
  std::vector<double>& r = basis_[0];
  while (true) {
    op.residual(x, r);
    ++result.products;
    result.residual = op.sup_norm(r);
    if (result.residual <= settings.target) {
      result.converged = true;
      break;
    }
    if (result.products >= settings.max_products) break;
    double beta = 0.0;
    const std::vector<double>* self = &r;
    op.dots(&self, 1, r, &beta);
    beta = std::sqrt(beta);
    if (!(beta > 0.0)) break;  // r = 0 to the last bit but above target: cannot happen; stop
    // Inside a cycle only ‖r‖₂ is known (the Givens residual), and ‖r‖₂ is up to √n × max |r|:
    // waiting for ‖r‖₂ ≤ target ran every cycle to its end. The ratio ‖r‖₂ / max |r| at the
    // cycle's start scales it into an estimate of max |r|; the cycle ends once that estimate is
    // below the target, the explicit residual then decides, and a miss costs one restart.
    const double spread = std::max(1.0, beta / result.residual);
    scaled_copy(1.0 / beta, r, r, op);
    std::fill(g_.begin(), g_.end(), 0.0);
    g_[0] = beta;
    int k = 0;  // Arnoldi vectors in use
    for (int j = 0; j < m && result.products < settings.max_products; ++j) {
      // w = (I − A) v_j, orthogonalised twice against v_0 … v_j (classical Gram–Schmidt:
      // one batch of reproducible dot products each time).
      op.apply(basis_[static_cast<size_t>(j)], w_);
      ++result.products;
      const std::vector<double>& v = basis_[static_cast<size_t>(j)];
      const auto size = static_cast<std::int64_t>(n);
#pragma omp parallel for schedule(static) num_threads(op.threads) if (size >= op.min_parallel)
      for (std::int64_t e = 0; e < size; ++e) w_[static_cast<size_t>(e)] = v[static_cast<size_t>(e)] - w_[static_cast<size_t>(e)];
      op.dots(pointers_.data(), j + 1, w_, h_.data());
      for (int i = 0; i <= j; ++i) y_[static_cast<size_t>(i)] = -h_[static_cast<size_t>(i)];
      add_combination(basis_, y_.data(), j + 1, w_, op);
      op.dots(pointers_.data(), j + 1, w_, h2_.data());
      for (int i = 0; i <= j; ++i) {
        y_[static_cast<size_t>(i)] = -h2_[static_cast<size_t>(i)];
        H(i, j) = h_[static_cast<size_t>(i)] + h2_[static_cast<size_t>(i)];
      }
      add_combination(basis_, y_.data(), j + 1, w_, op);
      double norm = 0.0;
      const std::vector<double>* wp = &w_;
      op.dots(&wp, 1, w_, &norm);
      norm = std::sqrt(norm);
      H(j + 1, j) = norm;
      // Givens rotations: the least-squares residual |g_{j+1}| is ‖r‖₂ of the iterate.
      for (int i = 0; i < j; ++i) {
        const double a = H(i, j), b = H(i + 1, j);
        H(i, j) = cosines_[static_cast<size_t>(i)] * a + sines_[static_cast<size_t>(i)] * b;
        H(i + 1, j) = -sines_[static_cast<size_t>(i)] * a + cosines_[static_cast<size_t>(i)] * b;
      }
      const double a = H(j, j), b = H(j + 1, j);
      const double rho = std::hypot(a, b);
      const double c = rho > 0.0 ? a / rho : 1.0, s = rho > 0.0 ? b / rho : 0.0;
      cosines_[static_cast<size_t>(j)] = c;
      sines_[static_cast<size_t>(j)] = s;
      H(j, j) = rho;
      H(j + 1, j) = 0.0;
      g_[static_cast<size_t>(j + 1)] = -s * g_[static_cast<size_t>(j)];
      g_[static_cast<size_t>(j)] = c * g_[static_cast<size_t>(j)];
      k = j + 1;
      if (!(norm > 0.0) || !(rho > 0.0)) break;  // the Krylov space is invariant: x is exact
      if (j + 1 < m) scaled_copy(1.0 / norm, w_, basis_[static_cast<size_t>(j + 1)], op);
      if (std::abs(g_[static_cast<size_t>(j + 1)]) <= spread * settings.target) break;
    }
    // x += V y with H y = g (upper triangular k × k).
    for (int i = k - 1; i >= 0; --i) {
      double sum = g_[static_cast<size_t>(i)];
      for (int l = i + 1; l < k; ++l) sum -= H(i, l) * y_[static_cast<size_t>(l)];
      y_[static_cast<size_t>(i)] = H(i, i) != 0.0 ? sum / H(i, i) : 0.0;
    }
    add_combination(basis_, y_.data(), k, x, op);
    if (result.products >= settings.max_products) {
      // The budget is spent: the caller gets x without a fresh residual (not converged).
      break;
    }
  }
  return result;
}

}  // namespace mlsr
