// The abstraction M̂ (SPEC §3) against independent truth:
//  - 1-D and 2-D (diagonal noise): every stored probability against our own
//    Gauss–Legendre quadrature of the Gaussian density over the cell, with mean
//    and covariance computed by hand from the raw model (A x̂ + B û + a + Bw μ,
//    Bw Σ Bwᵀ), not from the library's normalised model;
//  - correlated noise (rotated grid): Monte Carlo in the state frame;
//  - row identities (kept + truncated + outside = 1), truncation conservative
//    (entries never above the exact mass, nothing renormalised, truncated ≤
//    bound), outside mass in closed form, thread-count independence, and the
//    memory refusal.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/core/memory.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd mat(std::initializer_list<std::initializer_list<double>> rows) {
  MatrixXd m(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(rows.begin()->size()));
  Eigen::Index i = 0;
  for (const auto& r : rows) {
    Eigen::Index j = 0;
    for (double v : r) m(i, j++) = v;
    ++i;
  }
  return m;
}

VectorXd vec(std::initializer_list<double> values) {
  VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v(i++) = x;
  return v;
}

// ---------------------------------------------------------------------------
// Independent numerics

// Gauss–Legendre nodes and weights on [-1, 1] (Newton on P_n).
struct GaussLegendre {
  std::vector<double> x, w;
  explicit GaussLegendre(int n) : x(static_cast<size_t>(n)), w(static_cast<size_t>(n)) {
    for (int i = 0; i < n; ++i) {
      double z = std::cos(M_PI * (i + 0.75) / (n + 0.5)), dp = 0.0;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1.0, p1 = z;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1.0);
        const double dz = p1 / dp;
        z -= dz;
        if (std::abs(dz) < 1e-17) break;
      }
      x[static_cast<size_t>(i)] = z;
      w[static_cast<size_t>(i)] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
  }
};

const GaussLegendre& gl() {
  static const GaussLegendre rule(12);
  return rule;
}

// ∫_a^b N(t; m, s²) dt by composite Gauss–Legendre (panels ≤ s/2 wide).
double quad_mass_1d(double a, double b, double m, double s) {
  const auto& r = gl();
  const int panels = std::max(1, static_cast<int>(std::ceil((b - a) / (0.5 * s))));
  const double h = (b - a) / panels;
  double total = 0.0;
  for (int p = 0; p < panels; ++p) {
    const double lo = a + h * p, mid = lo + 0.5 * h;
    double sum = 0.0;
    for (size_t i = 0; i < r.x.size(); ++i) {
      const double t = (mid + 0.5 * h * r.x[i] - m) / s;
      sum += r.w[i] * std::exp(-0.5 * t * t);
    }
    total += sum * 0.5 * h;
  }
  return total / (s * std::sqrt(2.0 * M_PI));
}

// ∫ over the rectangle [a0,b0]×[a1,b1] of the 2-D density N(m, S) (any SPD S),
// tensor Gauss–Legendre (8 points per panel and axis) over the joint density.
struct Density2D {
  MatrixXd S, P;  // covariance, precision
  double norm, s0, s1;
  explicit Density2D(const MatrixXd& cov)
      : S(cov), P(cov.inverse()), norm(1.0 / (2.0 * M_PI * std::sqrt(cov.determinant()))),
        s0(std::sqrt(cov(0, 0))), s1(std::sqrt(cov(1, 1))) {}
};

double quad_mass_2d(const VectorXd& a, const VectorXd& b, const VectorXd& m, const Density2D& g) {
  static const GaussLegendre r(8);
  const int p0 = std::max(1, static_cast<int>(std::ceil((b(0) - a(0)) / (0.5 * g.s0))));
  const int p1 = std::max(1, static_cast<int>(std::ceil((b(1) - a(1)) / (0.5 * g.s1))));
  const double h0 = (b(0) - a(0)) / p0, h1 = (b(1) - a(1)) / p1;
  const double P00 = g.P(0, 0), P01 = g.P(0, 1), P11 = g.P(1, 1);
  double total = 0.0;
  for (int i = 0; i < p0; ++i)
    for (int j = 0; j < p1; ++j) {
      const double c0 = a(0) + h0 * (i + 0.5) - m(0), c1 = a(1) + h1 * (j + 0.5) - m(1);
      for (size_t k = 0; k < r.x.size(); ++k) {
        const double d0 = c0 + 0.5 * h0 * r.x[k];
        double inner = 0.0;
        for (size_t l = 0; l < r.x.size(); ++l) {
          const double d1 = c1 + 0.5 * h1 * r.x[l];
          inner += r.w[l] * std::exp(-0.5 * (P00 * d0 * d0 + 2.0 * P01 * d0 * d1 + P11 * d1 * d1));
        }
        total += r.w[k] * inner;
      }
    }
  return total * 0.25 * h0 * h1 * g.norm;
}

// Φ(x) and the mass outside [L, U] of N(m, s²), from std::erfc on the tail side.
double outside_1d(double L, double U, double m, double s) {
  return 0.5 * std::erfc((m - L) / (s * M_SQRT2)) + 0.5 * std::erfc((U - m) / (s * M_SQRT2));
}

MatrixXd cholesky(const MatrixXd& S) {
  const Eigen::Index n = S.rows();
  MatrixXd L = MatrixXd::Zero(n, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    double d = S(j, j);
    for (Eigen::Index k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    L(j, j) = std::sqrt(d);
    for (Eigen::Index i = j + 1; i < n; ++i) {
      double s = S(i, j);
      for (Eigen::Index k = 0; k < j; ++k) s -= L(i, k) * L(j, k);
      L(i, j) = s / L(j, j);
    }
  }
  return L;
}

// ---------------------------------------------------------------------------
// Problems

mlsr::Problem make_problem(mlsr::ModelSpec spec, VectorXd xlo, VectorXd xhi, std::vector<int> cells, VectorXd ulo,
                           VectorXd uhi, std::vector<int> points, double tolerance) {
  mlsr::Problem p;
  p.model = std::move(spec);
  p.state_space = {std::move(xlo), std::move(xhi)};
  p.cells = std::move(cells);
  p.input_space = {std::move(ulo), std::move(uhi)};
  p.input_points = std::move(points);
  p.truncation_tolerance = tolerance;
  return p;
}

mlsr::Problem carpark() {
  mlsr::ModelSpec s;
  s.A = mat({{0.9}});
  s.B = mat({{0.5}});
  s.C = mat({{1.0}});
  s.Bw = mat({{1.0}});
  s.offset = vec({0.0});
  s.noise_mean = vec({0.0});
  s.noise_cov = mat({{1.0}});
  return make_problem(s, vec({-10.0}), vec({10.0}), {200}, vec({-1.0}), vec({1.0}), {7}, 1e-9);
}

// Unstable negative A, offset, Bw ≠ 1, variance ≠ 1, μ ≠ 0, coarse cells.
mlsr::Problem odd1d() {
  mlsr::ModelSpec s;
  s.A = mat({{-1.3}});
  s.B = mat({{0.8}});
  s.C = mat({{1.0}});
  s.Bw = mat({{0.6}});
  s.offset = vec({0.7});
  s.noise_mean = vec({-0.4});
  s.noise_cov = mat({{2.5}});
  return make_problem(s, vec({-3.0}), vec({5.0}), {37}, vec({-2.0}), vec({1.0}), {4}, 1e-6);
}

// 2-D, non-trivial A and B, offset, Bw not diagonal but Bw Σ Bwᵀ diagonal.
mlsr::Problem diag2d() {
  mlsr::ModelSpec s;
  s.A = mat({{0.8, 0.3}, {-0.2, 0.7}});
  s.B = mat({{0.5, 0.0}, {0.1, 0.4}});
  s.C = MatrixXd::Identity(2, 2);
  s.Bw = mat({{0.6, 0.6}, {0.9, -0.9}});
  s.offset = vec({0.2, -0.1});
  s.noise_mean = vec({0.4, -0.3});
  s.noise_cov = 1.7 * MatrixXd::Identity(2, 2);
  return make_problem(s, vec({-4.0, -3.0}), vec({4.0, 5.0}), {24, 20}, vec({-1.0, 0.0}), vec({1.0, 2.0}), {3, 2},
                      1e-8);
}

// 2-D with correlated Σ: the grid lives in the noise eigenframe.
mlsr::Problem rotated2d() {
  mlsr::ModelSpec s;
  s.A = mat({{0.85, 0.2}, {-0.15, 0.9}});
  s.B = mat({{0.4}, {0.2}});
  s.C = MatrixXd::Identity(2, 2);
  s.Bw = mat({{1.0, 0.3}, {0.0, 0.8}});
  s.offset = vec({0.1, -0.2});
  s.noise_mean = vec({0.2, 0.1});
  s.noise_cov = mat({{0.5, 0.2}, {0.2, 0.3}});
  return make_problem(s, vec({-3.0, -2.0}), vec({3.0, 2.0}), {10, 9}, vec({-1.0}), vec({1.0}), {3}, 1e-6);
}

struct Built {
  mlsr::Problem problem;
  mlsr::LinearModel model;
  mlsr::Grid grid;
  MatrixXd inputs;
  mlsr::Abstraction abs;
};

Built build(const mlsr::Problem& p) {
  Built b{p, mlsr::make_linear_model(p.model), {}, {}, {}};
  b.grid = mlsr::make_grid(p, b.model);
  b.inputs = mlsr::make_input_points(p.input_space, p.input_points);
  b.abs = mlsr::build_abstraction(b.model, b.grid, b.inputs, p.truncation_tolerance, std::int64_t{1} << 32);
  return b;
}

// Our own input points: lower + (upper − lower)·i/(k − 1), C order.
MatrixXd own_inputs(const mlsr::Problem& p) {
  const int m = p.input_space.dim();
  int count = 1;
  for (int k : p.input_points) count *= k;
  MatrixXd u(count, m);
  for (int r = 0; r < count; ++r) {
    int rest = r;
    for (int d = m - 1; d >= 0; --d) {
      const int k = p.input_points[static_cast<size_t>(d)], i = rest % k;
      rest /= k;
      const double lo = p.input_space.lower(d), hi = p.input_space.upper(d);
      u(r, d) = k == 1 ? 0.5 * (lo + hi) : lo + (hi - lo) * i / (k - 1);
    }
  }
  return u;
}

// Collects failures so that a bug gives one readable message, not thousands.
struct Failures {
  std::int64_t count = 0;
  std::string first;
  template <class Message>
  void check(bool ok, const Message& message) {
    if (ok) return;
    if (count++ == 0) first = message();
  }
  std::string report() const { return std::to_string(count) + " failures; first: " + first; }
};

std::string where(std::int64_t cell, int u) {
  return "row (cell " + std::to_string(cell) + ", input " + std::to_string(u) + ")";
}

// Checks one row against exact cell masses (`exact`, per column; empty = skip)
// and an independent outside mass (NaN = skip).
void check_row(const mlsr::Abstraction& abs, std::int64_t cell, int u, const std::vector<double>& exact,
               double outside_ref, Failures& f) {
  const mlsr::TransitionMatrix& P = abs.transitions[static_cast<size_t>(u)];
  const double tol = abs.tolerance;
  double kept = 0.0;
  std::int32_t last = -1;
  std::vector<char> stored(exact.size(), 0);
  for (mlsr::TransitionMatrix::InnerIterator it(P, cell); it; ++it) {
    const std::int32_t col = it.col();
    const double v = it.value();
    f.check(col > last, [&] { return where(cell, u) + ": columns not increasing at " + std::to_string(col); });
    last = col;
    f.check(v >= tol && v <= 1.0, [&] {
      return where(cell, u) + ": stored entry " + std::to_string(v) + " below tolerance or above 1";
    });
    kept += v;
    if (!exact.empty()) {
      stored[static_cast<size_t>(col)] = 1;
      const double e = exact[static_cast<size_t>(col)];
      auto message = [&](const char* what) {
        std::ostringstream s;
        s.precision(17);
        s << where(cell, u) << " column " << col << ": stored " << v << ", exact " << e << what;
        return s.str();
      };
      // Conservative: never above the exact mass (no renormalisation).
      f.check(v <= e + 2e-15, [&] { return message(" (above the exact mass)"); });
      f.check(std::abs(v - e) <= 1e-13 + 1e-9 * e, [&] { return message(" (inaccurate)"); });
    }
  }
  const double out = abs.outside_mass(cell, u), trunc = abs.truncated_mass(cell, u),
               bound = abs.truncation_bound(cell, u);
  f.check(std::abs(kept + trunc + out - 1.0) <= 1e-12, [&] {
    std::ostringstream s;
    s.precision(17);
    s << where(cell, u) << ": kept " << kept << " + truncated " << trunc << " + outside " << out << " ≠ 1";
    return s.str();
  });
  f.check(trunc >= 0.0 && trunc <= bound, [&] {
    std::ostringstream s;
    s << where(cell, u) << ": truncated " << trunc << " not in [0, bound " << bound << "]";
    return s.str();
  });
  f.check(out >= 0.0 && out <= 1.0 + 1e-15, [&] { return where(cell, u) + ": outside mass not a probability"; });
  if (!std::isnan(outside_ref)) {
    f.check(std::abs(out - outside_ref) <= 1e-14 + 1e-9 * outside_ref, [&] {
      std::ostringstream s;
      s.precision(17);
      s << where(cell, u) << ": outside " << out << ", closed form " << outside_ref;
      return s.str();
    });
  }
  if (!exact.empty()) {
    double dropped = 0.0;
    for (size_t c = 0; c < exact.size(); ++c) {
      if (stored[c]) continue;
      dropped += exact[c];
      // Only masses below the tolerance may be dropped.
      f.check(exact[c] < tol * (1.0 + 1e-9) + 1e-300, [&] {
        std::ostringstream s;
        s << where(cell, u) << ": column " << c << " with exact mass " << exact[c] << " ≥ tolerance " << tol
          << " was dropped";
        return s.str();
      });
    }
    f.check(std::abs(dropped - trunc) <= 1e-13, [&] {
      std::ostringstream s;
      s << where(cell, u) << ": truncated " << trunc << ", exact dropped mass " << dropped;
      return s.str();
    });
    f.check(dropped <= bound + 1e-15, [&] {
      std::ostringstream s;
      s << where(cell, u) << ": exact dropped mass " << dropped << " above the bound " << bound;
      return s.str();
    });
  }
}

// 1-D: every row, every cell, against quadrature with hand-computed mean/std.
void check_1d(const mlsr::Problem& p) {
  const Built b = build(p);
  const auto& s = p.model;
  const double L = p.state_space.lower(0), U = p.state_space.upper(0);
  const int N = p.cells[0];
  const MatrixXd u = own_inputs(p);
  ASSERT_EQ(b.abs.num_cells(), N);
  ASSERT_EQ(b.abs.num_inputs(), u.rows());
  EXPECT_LT((b.abs.inputs - u).cwiseAbs().maxCoeff(), 1e-15);
  const double sd = std::abs(s.Bw(0, 0)) * std::sqrt(s.noise_cov(0, 0));
  std::vector<double> edges(static_cast<size_t>(N) + 1);
  for (int k = 0; k <= N; ++k) edges[static_cast<size_t>(k)] = L + (U - L) * k / N;
  Failures f;
  std::int64_t truncating_rows = 0;
  for (int k = 0; k < u.rows(); ++k) {
    for (int cell = 0; cell < N; ++cell) {
      const double c = L + (U - L) * (cell + 0.5) / N;
      const double mean = s.A(0, 0) * c + s.B(0, 0) * u(k, 0) + s.offset(0) + s.Bw(0, 0) * s.noise_mean(0);
      std::vector<double> exact(static_cast<size_t>(N));
      double total = 0.0;
      for (int j = 0; j < N; ++j) total += exact[static_cast<size_t>(j)] = quad_mass_1d(edges[j], edges[j + 1], mean, sd);
      const double out = outside_1d(L, U, mean, sd);
      // Our own quadrature and closed form are consistent.
      f.check(std::abs(total + out - 1.0) < 1e-13, [&] { return "reference quadrature inconsistent"; });
      check_row(b.abs, cell, k, exact, out, f);
      truncating_rows += b.abs.truncated_mass(cell, k) > 0.0;
    }
  }
  EXPECT_EQ(f.count, 0) << f.report();
  EXPECT_GT(truncating_rows, 0) << "the test problem should exercise truncation";
}

TEST(Abstraction1D, CarParkAgainstQuadrature) { check_1d(carpark()); }

TEST(Abstraction1D, UnstableOffsetScaledNoiseAgainstQuadrature) { check_1d(odd1d()); }

TEST(Abstraction1D, ZeroToleranceKeepsEverything) {
  mlsr::Problem p = odd1d();
  p.truncation_tolerance = 0.0;
  p.state_space = {vec({-3.0}), vec({3.0})};
  p.cells = {30};
  const Built b = build(p);
  for (int k = 0; k < b.abs.num_inputs(); ++k)
    for (int cell = 0; cell < 30; ++cell) {
      EXPECT_EQ(b.abs.transitions[static_cast<size_t>(k)].row(cell).nonZeros(), 30) << where(cell, k);
      EXPECT_LE(b.abs.truncated_mass(cell, k), 1e-15);
    }
}

// 2-D diagonal noise: every row's identities and closed-form outside mass;
// every third row also every cell against a 2-D quadrature of the joint density.
TEST(Abstraction2D, DiagonalNoiseAgainstQuadrature) {
  const mlsr::Problem p = diag2d();
  const Built b = build(p);
  ASSERT_FALSE(b.model.rotated);
  const auto& s = p.model;
  const MatrixXd u = own_inputs(p);
  ASSERT_EQ(u.rows(), 6);
  EXPECT_LT((b.abs.inputs - u).cwiseAbs().maxCoeff(), 1e-15);
  const MatrixXd cov = s.Bw * s.noise_cov * s.Bw.transpose();
  const VectorXd shift = s.offset + s.Bw * s.noise_mean;
  const VectorXd lo = p.state_space.lower, hi = p.state_space.upper;
  const int n0 = p.cells[0], n1 = p.cells[1];
  const VectorXd g = (hi - lo).array() / vec({1.0 * n0, 1.0 * n1}).array();
  const double sd0 = std::sqrt(cov(0, 0)), sd1 = std::sqrt(cov(1, 1));
  const Density2D density(cov);
  Failures f;
  std::int64_t truncating_rows = 0, quad_rows = 0;
  for (int k = 0; k < u.rows(); ++k) {
    for (int i = 0; i < n0; ++i)
      for (int j = 0; j < n1; ++j) {
        const std::int64_t cell = static_cast<std::int64_t>(i) * n1 + j;
        const VectorXd c = lo + vec({(i + 0.5) * g(0), (j + 0.5) * g(1)});
        const VectorXd mean = s.A * c + s.B * u.row(k).transpose() + shift;
        const double in0 = 1.0 - outside_1d(lo(0), hi(0), mean(0), sd0);
        const double in1 = 1.0 - outside_1d(lo(1), hi(1), mean(1), sd1);
        const double out = 1.0 - in0 * in1;
        std::vector<double> exact;
        if (cell % 4 == 0) {
          ++quad_rows;
          exact.assign(static_cast<size_t>(n0 * n1), 0.0);
          double total = 0.0;
          for (int a = 0; a < n0; ++a)
            for (int bb = 0; bb < n1; ++bb) {
              const VectorXd clo = lo + vec({a * g(0), bb * g(1)}), chi = lo + vec({(a + 1) * g(0), (bb + 1) * g(1)});
              // Cells beyond 12 σ in a coordinate hold < 1e-32: zero for our purposes.
              if (clo(0) > mean(0) + 12 * sd0 || chi(0) < mean(0) - 12 * sd0 || clo(1) > mean(1) + 12 * sd1 ||
                  chi(1) < mean(1) - 12 * sd1)
                continue;
              total += exact[static_cast<size_t>(a * n1 + bb)] = quad_mass_2d(clo, chi, mean, density);
            }
          f.check(std::abs(total + out - 1.0) < 1e-12, [&] { return "reference 2-D quadrature inconsistent"; });
        }
        check_row(b.abs, cell, k, exact, out, f);
        truncating_rows += b.abs.truncated_mass(cell, k) > 0.0;
      }
  }
  EXPECT_EQ(f.count, 0) << f.report();
  EXPECT_GT(truncating_rows, 0);
  EXPECT_GT(quad_rows, 700);
}

// The size estimate bounds what is built.
TEST(Abstraction, SizeEstimateBoundsTheBuild) {
  for (const mlsr::Problem& p : {carpark(), odd1d(), diag2d(), rotated2d()}) {
    const Built b = build(p);
    const mlsr::AbstractionSize size =
        mlsr::estimate_abstraction_size(b.grid, b.model, b.inputs.rows(), p.truncation_tolerance);
    EXPECT_LE(b.abs.nonzeros(), size.nonzeros_bound);
    std::int64_t per_row = 1;
    for (auto m : size.max_factors) per_row *= m;
    for (const auto& P : b.abs.transitions)
      for (Eigen::Index r = 0; r < P.rows(); ++r) EXPECT_LE(P.row(r).nonZeros(), per_row);
    const std::int64_t bytes = b.abs.nonzeros() * 12 + b.abs.num_cells() * b.abs.num_inputs() * 28;
    EXPECT_LE(bytes, size.bytes_bound);
  }
}

// Correlated Σ: Monte Carlo of x⁺ = A x̂ + B û + a + Bw w in the state frame with
// the raw μ, Σ, mapped to the grid frame, against the stored row.
TEST(AbstractionRotated, MonteCarloInStateFrame) {
  const mlsr::Problem p = rotated2d();
  const Built b = build(p);
  ASSERT_TRUE(b.model.rotated);
  const auto& s = p.model;
  const MatrixXd S = cholesky(s.noise_cov);
  const MatrixXd u = own_inputs(p);
  const mlsr::Grid& g = b.grid;
  const std::int64_t N = g.num_cells;

  // Rows of cells outside X are empty and all outside.
  std::int64_t outside_cells = 0;
  for (std::int64_t cell = 0; cell < N; ++cell) {
    if (g.inside[static_cast<size_t>(cell)]) continue;
    ++outside_cells;
    for (int k = 0; k < b.abs.num_inputs(); ++k) {
      EXPECT_EQ(b.abs.transitions[static_cast<size_t>(k)].row(cell).nonZeros(), 0);
      EXPECT_EQ(b.abs.outside_mass(cell, k), 1.0);
    }
  }
  ASSERT_GT(outside_cells, 0);
  // Row identities for every row.
  Failures f;
  for (int k = 0; k < b.abs.num_inputs(); ++k)
    for (std::int64_t cell = 0; cell < N; ++cell) check_row(b.abs, cell, k, {}, std::nan(""), f);
  EXPECT_EQ(f.count, 0) << f.report();

  // Rows to sample: a central cell, one near a corner of X (much outside mass),
  // and one in between, under different inputs.
  std::vector<std::pair<std::int64_t, int>> rows;
  auto inside_cell_near = [&](const VectorXd& x) {
    std::int64_t best = -1;
    double dist = 1e300;
    for (std::int64_t c = 0; c < N; ++c) {
      if (!g.inside[static_cast<size_t>(c)]) continue;
      const double d = (b.model.to_state_frame(g.center(c)) - x).norm();
      if (d < dist) dist = d, best = c;
    }
    return best;
  };
  rows.push_back({inside_cell_near(vec({0.0, 0.0})), 1});
  rows.push_back({inside_cell_near(vec({2.7, 1.8})), 2});
  rows.push_back({inside_cell_near(vec({-1.5, 0.8})), 0});
  rows.push_back({inside_cell_near(vec({-2.8, -1.8})), 0});

  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  const std::int64_t samples = 100000;
  const double z = 5.0;
  const double tol = p.truncation_tolerance;
  for (const auto& [cell, k] : rows) {
    ASSERT_GE(cell, 0);
    const VectorXd xhat = b.model.to_state_frame(g.center(cell));
    const VectorXd drift = s.A * xhat + s.B * u.row(k).transpose() + s.offset;
    std::vector<std::int64_t> counts(static_cast<size_t>(N), 0);
    std::int64_t outside = 0;
    VectorXd v(2);
    for (std::int64_t t = 0; t < samples; ++t) {
      v(0) = normal(rng);
      v(1) = normal(rng);
      const VectorXd x = drift + s.Bw * (s.noise_mean + S * v);
      const VectorXd zg = b.model.frame.transpose() * x;
      const std::int64_t c = g.cell_of(zg);
      // Our own cell finder in the grid frame, and membership of X in the state frame.
      std::int64_t own = -1;
      if ((zg.array() >= g.lower.array()).all() && (zg.array() <= g.upper.array()).all()) {
        own = 0;
        for (int d = 0; d < 2; ++d) {
          auto i = static_cast<std::int64_t>(std::floor((zg(d) - g.lower(d)) / g.widths(d)));
          i = std::min<std::int64_t>(i, g.cells[static_cast<size_t>(d)] - 1);
          own = own * g.cells[static_cast<size_t>(d)] + i;
        }
        if (!p.state_space.contains(b.model.to_state_frame(g.center(own)))) own = -1;
      }
      ASSERT_EQ(c, own) << "cell_of disagrees at x = " << x.transpose();
      if (c < 0) ++outside;
      else ++counts[static_cast<size_t>(c)];
    }
    const mlsr::TransitionMatrix& P = b.abs.transitions[static_cast<size_t>(k)];
    std::vector<double> stored(static_cast<size_t>(N), 0.0);
    for (mlsr::TransitionMatrix::InnerIterator it(P, cell); it; ++it) stored[static_cast<size_t>(it.col())] = it.value();
    const double Nd = static_cast<double>(samples);
    for (std::int64_t c = 0; c < N; ++c) {
      const double ps = stored[static_cast<size_t>(c)];
      // The true mass is the stored one, or below the tolerance when dropped.
      const double lo = ps, hi = ps > 0.0 ? ps : tol;
      const double count = static_cast<double>(counts[static_cast<size_t>(c)]);
      EXPECT_GE(count, Nd * lo - z * std::sqrt(Nd * lo * (1 - lo)) - 1.0) << where(cell, k) << " column " << c;
      EXPECT_LE(count, Nd * hi + z * std::sqrt(Nd * hi * (1 - hi)) + 6.0) << where(cell, k) << " column " << c;
    }
    const double po = b.abs.outside_mass(cell, k);
    const double po_hi = po + b.abs.truncation_bound(cell, k);
    EXPECT_GE(static_cast<double>(outside), Nd * po - z * std::sqrt(Nd * po * (1 - po)) - 1.0) << where(cell, k);
    EXPECT_LE(static_cast<double>(outside), Nd * po_hi + z * std::sqrt(Nd * po_hi * (1 - po_hi)) + 6.0)
        << where(cell, k);
  }
  // The corner row really tests the outside mass.
  EXPECT_GT(b.abs.outside_mass(rows[1].first, rows[1].second), 0.2);
}

// Same abstraction with 1 and 2 OpenMP threads, bit for bit.
TEST(Abstraction, IndependentOfThreadCount) {
  const int saved = omp_get_max_threads();
  for (const mlsr::Problem& p : {carpark(), diag2d(), rotated2d()}) {
    omp_set_num_threads(1);
    const Built one = build(p);
    omp_set_num_threads(2);
    const Built two = build(p);
    ASSERT_EQ(one.abs.num_inputs(), two.abs.num_inputs());
    for (int k = 0; k < one.abs.num_inputs(); ++k) {
      const auto& A = one.abs.transitions[static_cast<size_t>(k)];
      const auto& B = two.abs.transitions[static_cast<size_t>(k)];
      ASSERT_EQ(A.nonZeros(), B.nonZeros());
      EXPECT_TRUE(std::equal(A.outerIndexPtr(), A.outerIndexPtr() + A.rows() + 1, B.outerIndexPtr()));
      EXPECT_TRUE(std::equal(A.innerIndexPtr(), A.innerIndexPtr() + A.nonZeros(), B.innerIndexPtr()));
      EXPECT_TRUE(std::equal(A.valuePtr(), A.valuePtr() + A.nonZeros(), B.valuePtr()));
    }
    EXPECT_TRUE(one.abs.outside_mass == two.abs.outside_mass);
    EXPECT_TRUE(one.abs.truncated_mass == two.abs.truncated_mass);
    EXPECT_TRUE(one.abs.truncation_bound == two.abs.truncation_bound);
  }
  omp_set_num_threads(saved);
}

// Called from inside a parallel region (a nested region gets one thread), the
// build must still produce every row.
TEST(Abstraction, BuildInsideParallelRegion) {
  const mlsr::Problem p = diag2d();
  const Built reference = build(p);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(2);
  std::string error;
  mlsr::Abstraction nested;
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    {
      try {
        nested = mlsr::build_abstraction(reference.model, reference.grid, reference.inputs, p.truncation_tolerance,
                                         std::int64_t{1} << 32);
      } catch (const std::exception& e) {
        error = e.what();
      }
    }
  }
  omp_set_num_threads(saved);
  ASSERT_TRUE(error.empty()) << "build_abstraction inside an OpenMP parallel region failed: " << error;
  ASSERT_EQ(nested.nonzeros(), reference.abs.nonzeros());
  EXPECT_TRUE(nested.outside_mass == reference.abs.outside_mass);
}

std::int64_t status_bytes(const char* field) {
  std::ifstream status("/proc/self/status");
  std::string line;
  const std::string key = std::string(field) + ":";
  while (std::getline(status, line))
    if (line.rfind(key, 0) == 0) return std::stoll(line.substr(key.size())) * 1024;
  return -1;
}

// A huge grid with a tiny limit: refused with the size and the limit named,
// before the large arrays are allocated.
TEST(Abstraction, MemoryRefusal) {
  mlsr::Problem p = diag2d();
  p.model.Bw = MatrixXd::Identity(2, 2);
  p.model.noise_cov = MatrixXd::Identity(2, 2);
  p.state_space = {vec({-10.0, -10.0}), vec({10.0, 10.0})};
  p.cells = {1000, 1000};
  p.input_space = {vec({-1.0, -1.0}), vec({1.0, 1.0})};
  p.input_points = {7, 7};
  const mlsr::LinearModel model = mlsr::make_linear_model(p.model);
  const mlsr::Grid grid = mlsr::make_grid(p, model);
  const MatrixXd inputs = mlsr::make_input_points(p.input_space, p.input_points);
  const mlsr::AbstractionSize size = mlsr::estimate_abstraction_size(grid, model, inputs.rows(), 1e-9);
  const std::int64_t limit = std::int64_t{1} << 20;
  ASSERT_GT(size.bytes_bound, limit);

  // Reset the peak RSS (Linux ≥ 4.0) so that any large allocation shows.
  const bool can_reset = static_cast<bool>(std::ofstream("/proc/self/clear_refs") << "5");
  const std::int64_t rss_before = status_bytes("VmRSS");
  try {
    (void)mlsr::build_abstraction(model, grid, inputs, 1e-9, limit);
    FAIL() << "a " << mlsr::format_bytes(size.bytes_bound) << " abstraction was accepted under a 1 MiB limit";
  } catch (const mlsr::Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.kind(), mlsr::ErrorKind::bad_input);
    EXPECT_NE(what.find("1000000 cells"), std::string::npos) << what;
    EXPECT_NE(what.find("49 inputs"), std::string::npos) << what;
    EXPECT_NE(what.find(mlsr::format_bytes(size.bytes_bound)), std::string::npos) << what;
    EXPECT_NE(what.find(mlsr::format_bytes(limit)), std::string::npos) << what;
    EXPECT_NE(what.find("memory"), std::string::npos) << what;
  }
  if (can_reset && rss_before > 0) {
    const std::int64_t peak = status_bytes("VmHWM");
    // outside_mass alone would be 1e6 × 49 doubles = 392 MB.
    EXPECT_LT(peak - rss_before, std::int64_t{64} << 20) << "allocated before refusing";
  }
}

}  // namespace
