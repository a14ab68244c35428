// Similarity quantification on more random stable systems at the full λ grid
// (SPEC §5): every returned (F, λ, r) re-checked independently of the library,
// the joint λ compared with the 100-point grid for every pair, D shared.
// Minutes, hence `slow`; tests/unit/test_similarity.cpp has the quick version.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "synth/relation/similarity.hpp"

namespace mlsr {
namespace {

SimilarityInput random_system(int n, std::uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.05, 0.2);
  auto random_matrix = [&](int rows, int cols) {
    Eigen::MatrixXd m(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) m(i, j) = normal(generator);
    return m;
  };
  SimilarityInput input;
  const Eigen::MatrixXd A = random_matrix(n, n);
  input.A = A * (0.85 / A.eigenvalues().cwiseAbs().maxCoeff());
  input.Bw = 0.5 * random_matrix(n, n) + Eigen::MatrixXd::Identity(n, n);
  input.C = random_matrix(1 + static_cast<int>(seed % static_cast<std::uint64_t>(n)), n) /
            std::sqrt(static_cast<double>(n));
  input.cell_widths.resize(n);
  for (int d = 0; d < n; ++d) input.cell_widths(d) = uniform(generator);
  input.epsilon = {1.2, 0.7, 0.4};
  input.lambda_grid = 100;
  return input;
}

// The paper's LMIs and the appendix's implications, written out here (not
// check_pair): smallest relative eigenvalue, and worst sampled ratios.
void expect_valid(const SimilarityInput& s, const Eigen::MatrixXd& D, double eps_i, double eps_j,
                  const Eigen::MatrixXd& F, double lambda, double r) {
  const int n = static_cast<int>(s.A.rows()), p = static_cast<int>(s.Bw.cols());
  const double alpha = eps_j / eps_i;
  ASSERT_GT(lambda, 0.0);
  ASSERT_LT(lambda, alpha * alpha);
  Eigen::MatrixXd input(n + p, n + p);
  input << D / (eps_i * eps_i), F.transpose(), F, r * r * Eigen::MatrixXd::Identity(p, p);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(input).eigenvalues()(0),
            -1e-13 * input.norm());
  const Eigen::MatrixXd M = s.A + s.Bw * F;
  std::mt19937_64 generator(7);
  std::normal_distribution<double> normal;
  const Eigen::MatrixXd inverse_sqrt =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(D).operatorInverseSqrt();
  for (int mask = 0; mask < (1 << n); ++mask) {
    Eigen::VectorXd beta(n);
    for (int d = 0; d < n; ++d) beta(d) = ((mask >> d) & 1 ? 0.5 : -0.5) * s.cell_widths(d);
    Eigen::MatrixXd block = Eigen::MatrixXd::Zero(2 * n + 1, 2 * n + 1);
    block.block(0, 0, n, n) = lambda * D;
    block(n, n) = (alpha * alpha - lambda) * eps_i * eps_i;
    block.block(n + 1, 0, n, n) = D * M;
    block.block(0, n + 1, n, n) = (D * M).transpose();
    block.block(n + 1, n, n, 1) = D * beta;
    block.block(n, n + 1, 1, n) = (D * beta).transpose();
    block.block(n + 1, n + 1, n, n) = D;
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(block).eigenvalues()(0),
              -1e-13 * block.norm());
    for (int sample = 0; sample < 500; ++sample) {
      Eigen::VectorXd u(n);
      for (int d = 0; d < n; ++d) u(d) = normal(generator);
      const Eigen::VectorXd x = eps_i * inverse_sqrt * u.normalized();
      EXPECT_LE((F * x).norm(), r * (1.0 + 1e-9));
      const Eigen::VectorXd next = M * x - beta;
      EXPECT_LE(std::sqrt(next.dot(D * next)), eps_j * (1.0 + 1e-9));
    }
  }
}

TEST(SimilaritySlow, RandomStableSystemsFullGrid) {
  for (int n = 2; n <= 4; ++n)
    for (std::uint64_t seed = 11; seed <= 13; ++seed) {
      SCOPED_TRACE("n = " + std::to_string(n) + ", seed = " + std::to_string(seed));
      const SimilarityInput input = random_system(n, seed);
      const LayerSimilarity result = quantify_layers(input);
      EXPECT_LE(output_condition_ratio(input.C, result.set.D), 1.0);
      EXPECT_LT(result.delta(0, 0), 1.0);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          const double eps_i = input.epsilon[i], eps_j = input.epsilon[j];
          const PairSimilarity grid = quantify_pair(input, result.set.D, eps_i, eps_j, LambdaSearch::grid);
          if (!std::isfinite(result.r(i, j))) {  // infeasible (δ = 1 alone is not: r may be large)
            // The joint SDP found it infeasible: so must the grid.
            EXPECT_FALSE(grid.feasible) << i << "," << j;
            continue;
          }
          expect_valid(input, result.set.D, eps_i, eps_j, result.F[i][j], result.lambda(i, j),
                       result.r(i, j));
          if (grid.feasible) {
            expect_valid(input, result.set.D, eps_i, eps_j, grid.F, grid.lambda, grid.r);
            EXPECT_LE(result.r(i, j), grid.r * (1.0 + 1e-4) + 1e-5) << i << "," << j;
          }
        }
    }
}

}  // namespace
}  // namespace mlsr
