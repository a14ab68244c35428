// Similarity quantification (SPEC §5): the paper's car-park values, an exact
// 1-D reference, random multi-dimensional systems re-checked, bad input, and
// the SDP layer itself.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "common/error.hpp"
#include "support/test_support.hpp"
#include "synth/sdp_solver.hpp"
#include "synth/similarity.hpp"
#include "synth/similarity_check.hpp"
#include "synth/similarity_query.hpp"

namespace mlsr {
namespace {

Eigen::MatrixXd scalar(double value) { return Eigen::MatrixXd::Constant(1, 1, value); }

SimilarityInput carpark(std::vector<double> epsilon = {0.5, 0.1984}) {
  SimilarityInput input;
  input.A = scalar(0.9);
  input.Bw = scalar(1.0);
  input.C = scalar(1.0);
  input.cell_widths = Eigen::VectorXd::Constant(1, 0.1);
  input.epsilon = std::move(epsilon);
  input.D = scalar(1.0);
  return input;
}

// ----- the SDP layer ---------------------------------------------------------

// min y1 + y2 s.t. [[y1, 1], [1, y2]] ⪰ 0: optimum y1 = y2 = 1.
SdpProblem two_by_two() {
  SdpProblem problem;
  problem.num_variables = 2;
  problem.objective = Eigen::Vector2d(1.0, 1.0);
  LmiBlock block;
  block.constant = (Eigen::Matrix2d() << 0, 1, 1, 0).finished();
  block.terms.emplace_back(0, (Eigen::Matrix2d() << 1, 0, 0, 0).finished());
  block.terms.emplace_back(1, (Eigen::Matrix2d() << 0, 0, 0, 1).finished());
  problem.blocks.push_back(block);
  return problem;
}

TEST(SdpSolver, SolvesASmallProblem) {
  const SdpSolution solution = solve_sdp(two_by_two());
  ASSERT_EQ(solution.status, SdpStatus::solved);
  EXPECT_NEAR(solution.y(0), 1.0, 1e-6);
  EXPECT_NEAR(solution.y(1), 1.0, 1e-6);
  EXPECT_NEAR(solution.objective, 2.0, 1e-6);
}

TEST(SdpSolver, ReportsInfeasibility) {
  // y ⪰ 1 and −y ⪰ 0 (two 1×1 blocks): no y.
  SdpProblem problem;
  problem.num_variables = 1;
  problem.objective = Eigen::VectorXd::Ones(1);
  LmiBlock lower{scalar(-1.0), {{0, scalar(1.0)}}};
  LmiBlock upper{scalar(0.0), {{0, scalar(-1.0)}}};
  problem.blocks = {lower, upper};
  EXPECT_EQ(solve_sdp(problem).status, SdpStatus::infeasible);
}

TEST(SdpSolver, IgnoresParamFileAndPrintsNothing) {
  // CSDP would read ./param.csdp and print its iteration log to stdout.
  const std::string directory = test::make_temp_dir("sdp_param");
  test::write_file(directory + "/param.csdp",
                   "axtol=1.0e-1\natytol=1.0e-1\nobjtol=1.0e-1\npinftol=1.0e8\ndinftol=1.0e8\n"
                   "maxiter=1\nminstepfrac=0.90\nmaxstepfrac=0.97\nminstepp=1.0e-8\n"
                   "minstepd=1.0e-8\nusexzgap=1\ntweakgap=0\naffine=0\nprintlevel=3\n"
                   "perturbobj=1\nfastmode=0\n");
  const auto previous = std::filesystem::current_path();
  std::filesystem::current_path(directory);
  testing::internal::CaptureStdout();
  const SdpSolution solution = solve_sdp(two_by_two());
  const std::string printed = testing::internal::GetCapturedStdout();
  std::filesystem::current_path(previous);
  std::filesystem::remove_all(directory);
  EXPECT_EQ(printed, "");
  ASSERT_EQ(solution.status, SdpStatus::solved);  // maxiter = 1 would not converge
  EXPECT_NEAR(solution.y(0), 1.0, 1e-6);
}

TEST(SdpSolver, RejectsMalformedProblems) {
  SdpProblem problem = two_by_two();
  problem.objective = Eigen::VectorXd::Ones(3);
  EXPECT_THROW(solve_sdp(problem), Error);
  problem = two_by_two();
  problem.blocks[0].terms.pop_back();  // variable 1 appears nowhere
  EXPECT_THROW(solve_sdp(problem), Error);
}

// ----- the paper's car park (SPEC §5 reference) ----------------------------

TEST(Similarity, CarparkMatchesThePaper) {
  const LayerSimilarity result = quantify_layers(carpark());
  EXPECT_TRUE(result.warnings.empty());
  EXPECT_DOUBLE_EQ(result.D(0, 0), 1.0);
  EXPECT_LT(result.delta(0, 0), 1e-4);
  EXPECT_NEAR(result.delta(0, 1), 0.120, 0.002);
  EXPECT_NEAR(result.delta(1, 1), 0.0120, 0.0003);
  EXPECT_LT(result.delta(1, 0), 1e-4);
  // Every pair's certificate passes the independent re-check.
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      const PairCheck check = check_pair(carpark(), result.D, carpark().epsilon[i],
                                         carpark().epsilon[j], result.F[i][j], result.lambda(i, j),
                                         result.r(i, j));
      EXPECT_TRUE(check.passed) << i << "," << j << ": " << check.reason;
    }
}

TEST(Similarity, CarparkComputedDIsOne) {
  SimilarityInput input = carpark();
  input.D.reset();
  const LayerSimilarity result = quantify_layers(input);
  // Any d <= 1 makes layer 1 exactly invariant and C'C <= D needs d >= 1.
  EXPECT_NEAR(result.D(0, 0), 1.0, 1e-3);
  EXPECT_LT(result.delta(0, 0), 1e-4);
  EXPECT_GE(result.D(0, 0), 1.0);
  EXPECT_NEAR(result.delta(0, 1), 0.120, 0.002);
}

// ----- exact 1-D reference ---------------------------------------------------
//
// Scalar a, bw, c, D = d = c². With x'Dx ≤ ε² ⇔ |x| ≤ ε/√d, the input bound is
// |f| ε/√d ≤ r and the contraction (worst x and β = ±g/2, in D-norm)
// |a + bw f| ε + √d g/2 ≤ α ε. The smallest |f| is max(0, |a| − c)/|bw| with
// c = α − √d g/(2ε) (infeasible when c < 0), hence
//     r* = max(0, |a| − α + √d g/(2ε)) · ε / (|bw| √d).
// The S-procedure with one quadratic constraint is lossless, so the LMI optimum
// (over λ) is exactly r*.
double exact_r(double a, double bw, double d, double epsilon, double alpha, double width) {
  const double c = alpha - std::sqrt(d) * width / (2.0 * epsilon);
  if (c < 0.0) return std::numeric_limits<double>::infinity();
  return std::max(0.0, std::abs(a) - c) * epsilon / (std::abs(bw) * std::sqrt(d));
}

TEST(Similarity, ScalarClosedFormOverAGrid) {
  int compared = 0;
  for (const double a : {-1.3, -0.5, 0.3, 0.9, 1.2})
    for (const double epsilon : {0.2, 1.0})
      for (const double alpha : {0.5, 1.0, 1.8})
        for (const double width : {0.05, 0.3}) {
          SimilarityInput system;
          system.A = scalar(a);
          system.Bw = scalar(0.7);
          system.C = scalar(1.5);
          system.cell_widths = Eigen::VectorXd::Constant(1, width);
          const double d = 1.5 * 1.5;
          const double truth = exact_r(a, 0.7, d, epsilon, alpha, width);
          const PairSimilarity pair = quantify_pair(system, scalar(d), epsilon, alpha * epsilon);
          if (!std::isfinite(truth) || (truth > 0.0 && std::sqrt(d) * width / (2.0 * epsilon) > alpha - 1e-3)) {
            // Infeasible, or feasible only on a sliver the back-off may cut.
            if (!std::isfinite(truth)) {
              EXPECT_FALSE(pair.feasible) << a << " " << epsilon << " " << alpha;
            }
            continue;
          }
          ASSERT_TRUE(pair.feasible) << a << " " << epsilon << " " << alpha << " " << width << ": "
                                     << pair.failure;
          // Sound: never below the exact optimum; tight: the back-off costs little.
          EXPECT_GE(pair.r, truth * (1.0 - 1e-9)) << a << " " << epsilon << " " << alpha;
          EXPECT_LE(pair.r, truth + 1e-4 * (1.0 + truth)) << a << " " << epsilon << " " << alpha;
          EXPECT_DOUBLE_EQ(pair.delta, delta_from_r(pair.r));
          ++compared;
        }
  EXPECT_GT(compared, 40);
}

TEST(Similarity, ScalarGridSearchMatchesJoint) {
  // The λ grid (+ golden refinement) and the joint SDP agree with the truth.
  SimilarityInput system = carpark();
  const double truth = exact_r(0.9, 1.0, 1.0, 0.5, 0.3968, 0.1);
  const PairSimilarity grid = quantify_pair(system, scalar(1.0), 0.5, 0.1984, LambdaSearch::grid);
  const PairSimilarity joint = quantify_pair(system, scalar(1.0), 0.5, 0.1984, LambdaSearch::joint);
  ASSERT_TRUE(grid.feasible) << grid.failure;
  ASSERT_TRUE(joint.feasible) << joint.failure;
  EXPECT_NEAR(grid.r, truth, 1e-4);
  EXPECT_NEAR(joint.r, truth, 1e-4);
  EXPECT_LE(joint.r, grid.r + 1e-5);
  EXPECT_GE(grid.sdp_solves, 100);
  EXPECT_EQ(joint.sdp_solves, 1);
}

TEST(Similarity, DeltaFromRIsTheTotalVariationDistance) {
  EXPECT_LT(delta_from_r(0.0), 1e-15);
  EXPECT_EQ(delta_from_r(std::nan("")), 1.0);
  // 1 − 2Φ(−r/2) = 2Φ(r/2) − 1, in long double: never below it (rounded up).
  for (const double r : {1e-6, 0.01, 0.3, 1.0, 4.0, 20.0}) {
    const long double expected = 1.0L - 2.0L * 0.5L * std::erfc(static_cast<long double>(r) / 2.0L /
                                                                 std::sqrt(2.0L));
    EXPECT_NEAR(delta_from_r(r), static_cast<double>(expected), 1e-15);
    EXPECT_GE(static_cast<long double>(delta_from_r(r)), expected - 1e-19L) << r;
  }
  EXPECT_LE(delta_from_r(40.0), 1.0);
}

}  // namespace
}  // namespace mlsr
