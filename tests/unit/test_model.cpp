// Noise normalisation, the grid frame and the grid itself (SPEC §2–3), checked
// against hand computations and a Monte-Carlo simulation of the raw model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/core/error.hpp"
#include "common/model/grid.hpp"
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

// Hand-written Cholesky (lower), independent of Eigen's LLT.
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

// A 2-D model with p = 3 noise inputs, a correlated Σ whose variances are far
// from 1 and a non-zero mean: the two classic normalisation bugs (variance
// used as standard deviation; mean shifted by the scaled Bw) both show here.
mlsr::ModelSpec correlated_spec() {
  mlsr::ModelSpec s;
  s.A = mat({{0.8, 0.3}, {-0.2, 0.7}});
  s.B = mat({{0.5, 0.0}, {0.1, 0.4}});
  s.C = mat({{1.0, 0.0}});
  s.Bw = mat({{1.0, 0.5, 0.0}, {0.2, 1.5, -0.7}});
  s.offset = vec({0.25, -0.6});
  s.noise_mean = vec({1.5, -2.0, 0.75});
  s.noise_cov = mat({{4.0, 0.6, -0.3}, {0.6, 0.25, 0.1}, {-0.3, 0.1, 9.0}});
  return s;
}

TEST(Normalisation, ScalarHandComputed) {
  mlsr::ModelSpec s;
  s.A = mat({{0.9}});
  s.B = mat({{0.5}});
  s.C = mat({{1.0}});
  s.Bw = mat({{2.0}});
  s.offset = vec({0.3});
  s.noise_mean = vec({1.5});
  s.noise_cov = mat({{9.0}});  // variance 9: standard deviation 3
  MatrixXd Bw;
  VectorXd offset;
  mlsr::normalise_noise(s, Bw, offset);
  EXPECT_NEAR(std::abs(Bw(0, 0)), 6.0, 1e-14);        // 2 · 3, not 2 · 9
  EXPECT_NEAR(offset(0), 0.3 + 2.0 * 1.5, 1e-14);      // a + Bw μ = 3.3, not 0.3 + 6 · 1.5
  const mlsr::LinearModel m = mlsr::make_linear_model(s);
  EXPECT_FALSE(m.rotated);
  EXPECT_NEAR(m.noise_std(0), 6.0, 1e-14);
  EXPECT_NEAR(m.offset(0), 3.3, 1e-14);
  EXPECT_NEAR(m.A(0, 0), 0.9, 1e-15);
  EXPECT_NEAR(m.B(0, 0), 0.5, 1e-15);
  EXPECT_NEAR(m.C(0, 0), 1.0, 1e-15);
}

TEST(Normalisation, CorrelatedMatchesHandComputedMeanAndCovariance) {
  const mlsr::ModelSpec s = correlated_spec();
  // By hand: covariance Bw Σ Bwᵀ and mean shift a + Bw μ.
  const MatrixXd cov = s.Bw * s.noise_cov * s.Bw.transpose();
  const VectorXd shift = s.offset + s.Bw * s.noise_mean;

  MatrixXd Bw;
  VectorXd offset;
  mlsr::normalise_noise(s, Bw, offset);
  EXPECT_LT((Bw * Bw.transpose() - cov).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((offset - shift).cwiseAbs().maxCoeff(), 1e-13);

  // The two classic bugs would give these, which must differ from the truth.
  const MatrixXd S = cholesky(s.noise_cov);
  const MatrixXd wrong_cov = s.Bw * s.noise_cov * s.noise_cov.transpose() * s.Bw.transpose();
  const VectorXd wrong_shift = s.offset + s.Bw * S * s.noise_mean;
  EXPECT_GT((wrong_cov - cov).cwiseAbs().maxCoeff(), 1.0);
  EXPECT_GT((wrong_shift - shift).cwiseAbs().maxCoeff(), 0.5);

  const mlsr::LinearModel m = mlsr::make_linear_model(s);
  ASSERT_TRUE(m.rotated);  // Bw Σ Bwᵀ is not diagonal
  const MatrixXd& R = m.frame;
  const auto n = s.A.rows();
  EXPECT_LT((R.transpose() * R - MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff(), 1e-13);
  // Grid-frame noise covariance is diagonal = diag(noise_std²).
  const MatrixXd grid_cov = m.Bw * m.Bw.transpose();
  const MatrixXd diag = m.noise_std.array().square().matrix().asDiagonal();
  EXPECT_LT((grid_cov - diag).cwiseAbs().maxCoeff(), 1e-12);
  // Mapped back to the state frame, everything is the original model.
  EXPECT_LT((R * grid_cov * R.transpose() - cov).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((R * m.offset - shift).cwiseAbs().maxCoeff(), 1e-13);
  EXPECT_LT((R * m.A * R.transpose() - s.A).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((R * m.B - s.B).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((m.C * R.transpose() - s.C).cwiseAbs().maxCoeff(), 1e-14);
  const VectorXd x = vec({1.25, -0.5});
  EXPECT_LT((m.to_state_frame(m.to_grid_frame(x)) - x).norm(), 1e-14);
}

TEST(Normalisation, DiagonalCovarianceIsNotRotated) {
  mlsr::ModelSpec s;
  s.A = mat({{0.8, 0.3}, {-0.2, 0.7}});
  s.B = mat({{0.5}, {0.1}});
  s.C = MatrixXd::Identity(2, 2);
  // Bw not diagonal, but Bw Σ Bwᵀ = diag(0.72, 1.62)·1.7 is.
  s.Bw = mat({{0.6, 0.6}, {0.9, -0.9}});
  s.offset = vec({0.2, -0.1});
  s.noise_mean = vec({0.4, -0.3});
  s.noise_cov = 1.7 * MatrixXd::Identity(2, 2);
  const mlsr::LinearModel m = mlsr::make_linear_model(s);
  EXPECT_FALSE(m.rotated);
  EXPECT_TRUE(m.frame == MatrixXd::Identity(2, 2));
  EXPECT_NEAR(m.noise_std(0), std::sqrt(0.72 * 1.7), 1e-14);
  EXPECT_NEAR(m.noise_std(1), std::sqrt(1.62 * 1.7), 1e-14);
  EXPECT_NEAR(m.offset(0), 0.2 + 0.6 * 0.4 + 0.6 * -0.3, 1e-14);
  EXPECT_NEAR(m.offset(1), -0.1 + 0.9 * 0.4 - 0.9 * -0.3, 1e-14);
  EXPECT_TRUE(m.A == s.A);
}

// One step of the raw model, simulated in the state frame with the raw μ, Σ
// (own Cholesky, own sampler), against the mean and covariance implied by
// make_linear_model mapped back to the state frame.
TEST(Normalisation, MonteCarloOneStepMeanAndCovariance) {
  const mlsr::ModelSpec s = correlated_spec();
  const mlsr::LinearModel m = mlsr::make_linear_model(s);
  const VectorXd x = vec({1.0, -2.0}), u = vec({0.5, -1.0});
  const MatrixXd S = cholesky(s.noise_cov);

  std::mt19937_64 rng(20261214);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int N = 200000;
  VectorXd sum = VectorXd::Zero(2);
  MatrixXd sum2 = MatrixXd::Zero(2, 2);
  VectorXd v(3);
  for (int k = 0; k < N; ++k) {
    for (int j = 0; j < 3; ++j) v(j) = normal(rng);
    const VectorXd w = s.noise_mean + S * v;
    const VectorXd next = s.A * x + s.B * u + s.offset + s.Bw * w;
    sum += next;
    sum2 += next * next.transpose();
  }
  const VectorXd mean = sum / N;
  const MatrixXd cov = (sum2 - N * mean * mean.transpose()) / (N - 1);

  // Model prediction, grid frame → state frame.
  const VectorXd z = m.to_grid_frame(x);
  const VectorXd predicted_mean = m.to_state_frame(m.A * z + m.B * u + m.offset);
  const MatrixXd grid_cov = m.noise_std.array().square().matrix().asDiagonal();
  const MatrixXd predicted_cov = m.frame * grid_cov * m.frame.transpose();

  for (int i = 0; i < 2; ++i) {
    const double se = std::sqrt(predicted_cov(i, i) / N);
    EXPECT_NEAR(mean(i), predicted_mean(i), 5.0 * se) << "coordinate " << i;
    for (int j = 0; j < 2; ++j) {
      const double se_cov =
          std::sqrt((predicted_cov(i, i) * predicted_cov(j, j) + predicted_cov(i, j) * predicted_cov(i, j)) / N);
      EXPECT_NEAR(cov(i, j), predicted_cov(i, j), 5.0 * se_cov) << "entry " << i << "," << j;
    }
  }
}

TEST(Normalisation, SingularNoiseIsRefused) {
  mlsr::ModelSpec s;
  s.A = MatrixXd::Identity(2, 2) * 0.9;
  s.B = mat({{1.0}, {0.0}});
  s.C = MatrixXd::Identity(2, 2);
  s.offset = VectorXd::Zero(2);
  for (const MatrixXd& Bw : {mat({{1.0}, {1.0}}), mat({{1.0, 0.0}, {0.0, 0.0}}), mat({{1.0, 2.0}, {2.0, 4.0}})}) {
    s.Bw = Bw;
    s.noise_mean = VectorXd::Zero(Bw.cols());
    s.noise_cov = MatrixXd::Identity(Bw.cols(), Bw.cols());
    try {
      (void)mlsr::make_linear_model(s);
      ADD_FAILURE() << "singular Bw Bwᵀ accepted for Bw =\n" << Bw;
    } catch (const mlsr::Error& e) {
      EXPECT_EQ(e.kind(), mlsr::ErrorKind::bad_input);
      EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("Bw"), std::string::npos) << e.what();
    }
  }
}

TEST(Normalisation, NonPositiveDefiniteCovarianceIsRefused) {
  mlsr::ModelSpec s;
  s.A = mat({{0.9}});
  s.B = mat({{0.5}});
  s.C = mat({{1.0}});
  s.Bw = mat({{1.0, 1.0}});
  s.offset = vec({0.0});
  s.noise_mean = vec({0.0, 0.0});
  s.noise_cov = mat({{1.0, 2.0}, {2.0, 1.0}});
  MatrixXd Bw;
  VectorXd offset;
  EXPECT_THROW(mlsr::normalise_noise(s, Bw, offset), mlsr::Error);
}

// ---------------------------------------------------------------------------
// Grid

mlsr::Problem grid_problem(const VectorXd& lower, const VectorXd& upper, std::vector<int> cells) {
  mlsr::Problem p;
  const auto n = lower.size();
  p.model.A = MatrixXd::Identity(n, n) * 0.5;
  p.model.B = MatrixXd::Identity(n, 1);
  p.model.C = MatrixXd::Identity(n, n);
  p.model.Bw = MatrixXd::Identity(n, n);
  p.model.offset = VectorXd::Zero(n);
  p.model.noise_mean = VectorXd::Zero(n);
  p.model.noise_cov = MatrixXd::Identity(n, n);
  p.state_space = {lower, upper};
  p.cells = std::move(cells);
  return p;
}

TEST(Grid, CentresAndCOrder) {
  const mlsr::Problem p = grid_problem(vec({0.0, -1.0}), vec({8.0, 2.0}), {8, 6});
  const mlsr::LinearModel m = mlsr::make_linear_model(p.model);
  const mlsr::Grid g = mlsr::make_grid(p, m);
  ASSERT_EQ(g.num_cells, 48);
  ASSERT_EQ(g.dim(), 2);
  EXPECT_EQ(g.strides, (std::vector<std::int64_t>{6, 1}));
  EXPECT_DOUBLE_EQ(g.widths(0), 1.0);
  EXPECT_DOUBLE_EQ(g.widths(1), 0.5);
  const MatrixXd all = g.centers();
  ASSERT_EQ(all.rows(), 48);
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 6; ++j) {
      const std::int64_t cell = i * 6 + j;  // last dimension fastest
      const VectorXd c = g.center(cell);
      EXPECT_DOUBLE_EQ(c(0), 0.5 + i);
      EXPECT_DOUBLE_EQ(c(1), -1.0 + 0.25 + 0.5 * j);
      EXPECT_EQ(all.row(cell), c.transpose());
      EXPECT_EQ(g.cell_of(c), cell);
    }
  }
  EXPECT_TRUE(std::all_of(g.inside.begin(), g.inside.end(), [](auto v) { return v == 1; }));
}

TEST(Grid, CellOfBoundaries) {
  const mlsr::Problem p = grid_problem(vec({0.0, -1.0}), vec({8.0, 2.0}), {8, 6});
  const mlsr::LinearModel m = mlsr::make_linear_model(p.model);
  const mlsr::Grid g = mlsr::make_grid(p, m);
  // Lower edges belong to their cell (half-open cells).
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 6; ++j) EXPECT_EQ(g.cell_of(vec({1.0 * i, -1.0 + 0.5 * j})), i * 6 + j) << i << "," << j;
  // Just below an interior edge: the previous cell.
  EXPECT_EQ(g.cell_of(vec({std::nextafter(3.0, 0.0), 0.0})), 2 * 6 + 2);
  // The upper face is closed on the last cell.
  EXPECT_EQ(g.cell_of(vec({8.0, 2.0})), 47);
  EXPECT_EQ(g.cell_of(vec({8.0, -1.0})), 42);
  EXPECT_EQ(g.cell_of(vec({0.0, 2.0})), 5);
  // Outside → -1.
  EXPECT_EQ(g.cell_of(vec({std::nextafter(8.0, 9.0), 0.0})), -1);
  EXPECT_EQ(g.cell_of(vec({std::nextafter(0.0, -1.0), 0.0})), -1);
  EXPECT_EQ(g.cell_of(vec({1.0, std::nextafter(2.0, 3.0)})), -1);
  EXPECT_EQ(g.cell_of(vec({1.0, -1.5})), -1);
  EXPECT_EQ(g.cell_of(vec({std::nan(""), 0.0})), -1);
  EXPECT_EQ(g.cell_of(vec({1e300, 0.0})), -1);
}

// With widths that are not representable (0.1), the lower edge of cell k as the
// abstraction computes it (lower + k·g, see abstraction.cpp) must still map to
// cell k; otherwise Π and the transition probabilities use different cells.
TEST(Grid, CellOfLowerEdgesCarPark) {
  const mlsr::Problem p = grid_problem(vec({-10.0}), vec({10.0}), {200});
  const mlsr::LinearModel m = mlsr::make_linear_model(p.model);
  const mlsr::Grid g = mlsr::make_grid(p, m);
  ASSERT_NEAR(g.widths(0), 0.1, 1e-15);
  int wrong = 0;
  std::string first;
  for (int k = 0; k < 200; ++k) {
    const double edge = g.lower(0) + g.widths(0) * k;
    const std::int64_t c = g.cell_of(vec({edge}));
    if (c != k) {
      if (!wrong) first = "edge " + std::to_string(k) + " (x = " + std::to_string(edge) + ") → cell " + std::to_string(c);
      ++wrong;
    }
    // Centres always map to their own cell.
    EXPECT_EQ(g.cell_of(g.center(k)), k);
  }
  EXPECT_EQ(wrong, 0) << "Grid::cell_of maps " << wrong << " of 200 lower edges lower + k·g to cell k−1 (first: " << first << ")";
  EXPECT_EQ(g.cell_of(vec({10.0})), 199);
  EXPECT_EQ(g.cell_of(vec({-10.0})), 0);
}

TEST(Grid, DeviationVertices) {
  const mlsr::Problem p = grid_problem(vec({0.0, -1.0, 2.0}), vec({8.0, 2.0, 3.0}), {8, 6, 4});
  const mlsr::LinearModel m = mlsr::make_linear_model(p.model);
  const mlsr::Grid g = mlsr::make_grid(p, m);
  const MatrixXd v = g.deviation_vertices();
  ASSERT_EQ(v.rows(), 3);
  ASSERT_EQ(v.cols(), 8);
  const VectorXd half = vec({0.5, 0.25, 0.125});
  std::set<std::vector<int>> signs;
  for (int k = 0; k < 8; ++k) {
    std::vector<int> s;
    for (int d = 0; d < 3; ++d) {
      EXPECT_DOUBLE_EQ(std::abs(v(d, k)), half(d));
      s.push_back(v(d, k) > 0 ? 1 : -1);
    }
    signs.insert(s);
  }
  EXPECT_EQ(signs.size(), 8u);  // every vertex of the box, once
}

TEST(Grid, RotatedFrameBoundingBoxAndInside) {
  mlsr::Problem p = grid_problem(vec({-3.0, -2.0}), vec({3.0, 2.0}), {10, 9});
  p.model.noise_cov = mat({{1.0, 0.6}, {0.6, 0.8}});
  const mlsr::LinearModel m = mlsr::make_linear_model(p.model);
  ASSERT_TRUE(m.rotated);
  const mlsr::Grid g = mlsr::make_grid(p, m);
  // Bounding box of the rotated corners of X.
  VectorXd lo = VectorXd::Constant(2, 1e300), hi = VectorXd::Constant(2, -1e300);
  for (double a : {-3.0, 3.0})
    for (double b : {-2.0, 2.0}) {
      const VectorXd z = m.frame.transpose() * vec({a, b});
      lo = lo.cwiseMin(z);
      hi = hi.cwiseMax(z);
    }
  EXPECT_LT((g.lower - lo).cwiseAbs().maxCoeff(), 1e-13);
  EXPECT_LT((g.upper - hi).cwiseAbs().maxCoeff(), 1e-13);
  int inside = 0;
  for (std::int64_t c = 0; c < g.num_cells; ++c) {
    const VectorXd x = m.frame * g.center(c);
    const bool in_x = x(0) >= -3 && x(0) <= 3 && x(1) >= -2 && x(1) <= 2;
    EXPECT_EQ(static_cast<bool>(g.inside[static_cast<size_t>(c)]), in_x) << "cell " << c;
    EXPECT_EQ(g.cell_of(g.center(c)), in_x ? c : -1);
    inside += in_x;
  }
  EXPECT_GT(inside, 10);
  EXPECT_LT(inside, g.num_cells);
}

TEST(InputPoints, SevenOnUnitInterval) {
  mlsr::Box U{vec({-1.0}), vec({1.0})};
  const MatrixXd u = mlsr::make_input_points(U, {7});
  ASSERT_EQ(u.rows(), 7);
  ASSERT_EQ(u.cols(), 1);
  const double expected[] = {-1.0, -2.0 / 3.0, -1.0 / 3.0, 0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0};
  for (int k = 0; k < 7; ++k) EXPECT_NEAR(u(k, 0), expected[k], 2e-16) << k;
  EXPECT_EQ(u(0, 0), -1.0);  // end points exactly
  EXPECT_EQ(u(6, 0), 1.0);
}

TEST(InputPoints, TwoDimensionalCOrderAndMidpoint) {
  mlsr::Box U{vec({0.0, -1.0, 2.0}), vec({1.0, 1.0, 4.0})};
  const MatrixXd u = mlsr::make_input_points(U, {2, 3, 1});
  ASSERT_EQ(u.rows(), 6);
  ASSERT_EQ(u.cols(), 3);
  const double a[] = {0.0, 1.0}, b[] = {-1.0, 0.0, 1.0};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j) {
      const int k = i * 3 + j;  // last dimension fastest
      EXPECT_DOUBLE_EQ(u(k, 0), a[i]);
      EXPECT_DOUBLE_EQ(u(k, 1), b[j]);
      EXPECT_DOUBLE_EQ(u(k, 2), 3.0);  // one point → the midpoint
    }
}

}  // namespace
