// Similarity quantification (SPEC §5): the paper's car-park values, an exact
// 1-D reference, random multi-dimensional systems re-checked, bad input, and
// the SDP layer itself.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <random>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "support/test_support.hpp"
#include "synth/lmi/sdp_solver.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_check.hpp"
#include "synth/relation/similarity_query.hpp"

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
  EXPECT_DOUBLE_EQ(result.set.D(0, 0), 1.0);
  EXPECT_LT(result.delta(0, 0), 1e-4);
  EXPECT_NEAR(result.delta(0, 1), 0.120, 0.002);
  EXPECT_NEAR(result.delta(1, 1), 0.0120, 0.0003);
  EXPECT_LT(result.delta(1, 0), 1e-4);
  // Every pair's certificate passes the independent re-check.
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      const PairCheck check = check_pair(carpark(), result.set.D, carpark().epsilon[i],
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
  EXPECT_NEAR(result.set.D(0, 0), 1.0, 1e-3);
  EXPECT_LT(result.delta(0, 0), 1e-4);
  EXPECT_GE(result.set.D(0, 0), 1.0);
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
  EXPECT_EQ(delta_from_r(0.0), 0.0);  // exact: the two kernels coincide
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


// ----- multi-dimensional, random stable systems -----------------------------

struct RandomSystem {
  SimilarityInput input;
};

// Seeded: A with spectral radius `radius`, Bw square and invertible, C with
// q ≤ n rows, widths in [0.05, 0.2].
SimilarityInput random_system(int n, std::uint64_t seed, double radius = 0.8) {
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
  Eigen::MatrixXd A = random_matrix(n, n);
  const double spectral_radius = A.eigenvalues().cwiseAbs().maxCoeff();
  input.A = A * (radius / spectral_radius);
  input.Bw = 0.5 * random_matrix(n, n) + Eigen::MatrixXd::Identity(n, n);
  const int q = 1 + static_cast<int>(seed % static_cast<std::uint64_t>(n));
  input.C = random_matrix(q, n) / std::sqrt(static_cast<double>(n));
  input.cell_widths.resize(n);
  for (int d = 0; d < n; ++d) input.cell_widths(d) = uniform(generator);
  return input;
}

// The paper's LMIs at (F, λ, r), written out here independently of
// check_pair: the smallest eigenvalue over the input block and all vertices.
double smallest_lmi_eigenvalue(const SimilarityInput& s, const Eigen::MatrixXd& D, double eps_i,
                               double eps_j, const Eigen::MatrixXd& F, double lambda, double r) {
  const int n = static_cast<int>(s.A.rows()), p = static_cast<int>(s.Bw.cols());
  const double alpha = eps_j / eps_i;
  Eigen::MatrixXd input(n + p, n + p);
  input << D / (eps_i * eps_i), F.transpose(), F, r * r * Eigen::MatrixXd::Identity(p, p);
  double smallest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(input).eigenvalues()(0) /
                    input.norm();
  for (int mask = 0; mask < (1 << n); ++mask) {
    Eigen::VectorXd beta(n);
    for (int d = 0; d < n; ++d) beta(d) = ((mask >> d) & 1 ? 0.5 : -0.5) * s.cell_widths(d);
    Eigen::MatrixXd block = Eigen::MatrixXd::Zero(2 * n + 1, 2 * n + 1);
    const Eigen::MatrixXd DM = D * (s.A + s.Bw * F);
    block.block(0, 0, n, n) = lambda * D;
    block(n, n) = (alpha * alpha - lambda) * eps_i * eps_i;
    block.block(n + 1, 0, n, n) = DM;
    block.block(0, n + 1, n, n) = DM.transpose();
    block.block(n + 1, n, n, 1) = D * beta;
    block.block(n, n + 1, 1, n) = (D * beta).transpose();
    block.block(n + 1, n + 1, n, n) = D;
    smallest = std::min(smallest, Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(block)
                                          .eigenvalues()(0) / block.norm());
  }
  return smallest;
}

// Worst ratios of the two implications over many boundary points (own seed).
std::pair<double, double> worst_implication_ratios(const SimilarityInput& s, const Eigen::MatrixXd& D,
                                                   double eps_i, double eps_j,
                                                   const Eigen::MatrixXd& F, double r) {
  const int n = static_cast<int>(s.A.rows());
  std::mt19937_64 generator(99);
  std::normal_distribution<double> normal;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(D);
  const Eigen::MatrixXd inverse_sqrt = eigen.operatorInverseSqrt();
  double input_ratio = 0.0, contraction_ratio = 0.0;
  for (int sample = 0; sample < 2000; ++sample) {
    Eigen::VectorXd u(n);
    for (int d = 0; d < n; ++d) u(d) = normal(generator);
    const Eigen::VectorXd x = eps_i * inverse_sqrt * u.normalized();  // xᵀDx = ε_i²
    input_ratio = std::max(input_ratio, (F * x).norm() / r);
    for (int mask = 0; mask < (1 << n); ++mask) {
      Eigen::VectorXd beta(n);
      for (int d = 0; d < n; ++d) beta(d) = ((mask >> d) & 1 ? 0.5 : -0.5) * s.cell_widths(d);
      const Eigen::VectorXd next = (s.A + s.Bw * F) * x - beta;
      contraction_ratio = std::max(contraction_ratio, std::sqrt(next.dot(D * next)) / (eps_j));
    }
  }
  return {input_ratio, contraction_ratio};
}

// Quantifies a random system and re-checks every pair independently.
// (tests/slow/test_similarity_random.cpp runs more seeds at the full λ grid.)
void expect_certified(SimilarityInput input, bool compare_with_grid) {
  const int n = static_cast<int>(input.A.rows());
  const LayerSimilarity result = quantify_layers(input);
  // One D, symmetric positive definite, with C'C ⪯ D.
  ASSERT_EQ(result.set.D.rows(), n);
  EXPECT_LT((result.set.D - result.set.D.transpose()).norm(), 1e-12 * result.set.D.norm());
  const Eigen::MatrixXd gap = result.set.D - input.C.transpose() * input.C;
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(gap).eigenvalues()(0),
            -1e-12 * result.set.D.norm());
  const int L = static_cast<int>(input.epsilon.size());
  int feasible = 0;
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) {
      if (result.delta(i, j) >= 1.0) continue;
      ++feasible;
      const double eps_i = input.epsilon[i], eps_j = input.epsilon[j];
      const Eigen::MatrixXd& F = result.F[i][j];
      const double r = result.r(i, j), lambda = result.lambda(i, j);
      EXPECT_GT(lambda, 0.0);
      EXPECT_LT(lambda, eps_j * eps_j / (eps_i * eps_i));
      EXPECT_GE(smallest_lmi_eigenvalue(input, result.set.D, eps_i, eps_j, F, lambda, r), -1e-13)
          << i << "," << j;
      const auto [input_ratio, contraction_ratio] =
          worst_implication_ratios(input, result.set.D, eps_i, eps_j, F, r);
      EXPECT_LE(input_ratio, 1.0 + 1e-9) << i << "," << j;
      EXPECT_LE(contraction_ratio, 1.0 + 1e-9) << i << "," << j;
      EXPECT_EQ(result.delta(i, j), delta_from_r(r));
      // The joint λ is at least as good as the 100-point grid (+ refinement).
      if (compare_with_grid) {
        SimilarityInput full = input;
        full.lambda_grid = 100;
        const PairSimilarity grid = quantify_pair(full, result.set.D, eps_i, eps_j, LambdaSearch::grid);
        ASSERT_TRUE(grid.feasible) << grid.failure;
        EXPECT_LE(r, grid.r * (1.0 + 1e-4) + 1e-5) << i << "," << j;  // margins: δ within 4e-6
      }
    }
  EXPECT_GE(feasible, 1);  // at least layer 1's self-pair, which chose D
  EXPECT_LT(result.delta(0, 0), 1.0);
  // Coarser target layers are easier: δ non-increasing along each row to the left.
  for (int i = 0; i < L; ++i)
    for (int j = 1; j < L; ++j) EXPECT_LE(result.delta(i, j - 1), result.delta(i, j) + 1e-6);
}

TEST(Similarity, RandomStableSystemsAreCertified) {
  for (int n = 2; n <= 4; ++n) {
    SCOPED_TRACE("n = " + std::to_string(n));
    SimilarityInput input = random_system(n, 1000 * static_cast<std::uint64_t>(n) + 1);
    input.epsilon = {1.0, 0.6, 0.35};
    input.lambda_grid = 10;  // for D only: pairs optimise λ jointly; keeps this test fast
    expect_certified(input, n == 2);
  }
}

TEST(Similarity, DeltaDecreasesWhenEpsilonGrows) {
  // A contractive in the Euclidean norm and D = I fixed (C'C ⪯ I): then
  // F/k certifies kε whenever F certifies ε, so r (hence δ) cannot grow with ε.
  for (int n = 2; n <= 3; ++n) {
    SimilarityInput input = random_system(n, 77 + static_cast<std::uint64_t>(n), 0.5);
    input.A *= 0.97 / input.A.operatorNorm();  // ‖A‖ = 0.97: r > 0 over the range
    input.C /= std::max(1.0, input.C.operatorNorm());
    input.D = Eigen::MatrixXd::Identity(n, n);
    const std::vector<SweepPoint> sweep = sweep_self_pair(input, sweep_epsilons(0.3, 1.5, 12));
    ASSERT_EQ(sweep.size(), 12u);
    int positive = 0;
    for (std::size_t k = 0; k < sweep.size(); ++k) {
      ASSERT_TRUE(sweep[k].feasible) << sweep[k].epsilon;
      EXPECT_EQ(sweep[k].D, *input.D);
      if (sweep[k].delta > 1e-3) ++positive;
      if (k > 0) {
        EXPECT_LE(sweep[k].delta, sweep[k - 1].delta + 1e-6) << sweep[k].epsilon;
      }
    }
    EXPECT_GE(positive, 2);  // the sweep covers the interesting range
  }
}

TEST(Similarity, CarparkSweepMatchesTheClosedForm) {
  SimilarityInput input = carpark();
  const std::vector<SweepPoint> sweep = sweep_self_pair(input, sweep_epsilons(0.1, 1.0, 10));
  for (const SweepPoint& point : sweep) {
    ASSERT_TRUE(point.feasible);
    const double truth = exact_r(0.9, 1.0, 1.0, point.epsilon, 1.0, 0.1);
    EXPECT_GE(point.r, truth);
    EXPECT_NEAR(point.r, truth, 1e-4) << point.epsilon;
  }
}

TEST(Similarity, SweepWithComputedD) {
  SimilarityInput input = random_system(2, 5);
  const std::vector<SweepPoint> sweep = sweep_self_pair(input, sweep_epsilons(0.5, 1.5, 3));
  for (const SweepPoint& point : sweep) {
    ASSERT_TRUE(point.feasible);
    EXPECT_LE(output_condition_ratio(input.C, point.D), 1.0);
    EXPECT_TRUE(check_pair(input, point.D, point.epsilon, point.epsilon,
                           quantify_pair(input, point.D, point.epsilon, point.epsilon).F,
                           point.lambda, point.r)
                    .passed);
  }
}

// ----- inverse query ---------------------------------------------------------

TEST(Similarity, InverseQueryFindsTheCarparkSecondLayer) {
  // Closed form: δ_12(α) = erf(r/(2√2)) with r = (1 − α)·ε_1 for ε_1 = 0.5
  // (|a| − α + g/(2ε) = 0.9 − α + 0.1); invert for the target by bisection.
  const double target = 0.12;
  double low = 0.0, high = 1.0;
  for (int k = 0; k < 200; ++k) {
    const double alpha = 0.5 * (low + high);
    (delta_from_r((1.0 - alpha) * 0.5) > target ? low : high) = alpha;
  }
  const double expected = high * 0.5;
  const InverseQueryResult result =
      smallest_epsilon_for_delta(carpark(), scalar(1.0), 0.5, target, 1e-5);
  EXPECT_NEAR(result.epsilon_to, expected, 1e-4);
  EXPECT_GE(result.epsilon_to, expected - 1e-6);  // on the feasible side
  EXPECT_TRUE(result.pair.feasible);
  EXPECT_LE(result.pair.delta, target);
  EXPECT_NEAR(result.epsilon_to, 0.1984, 2e-3);  // the paper's choice
  EXPECT_THROW(smallest_epsilon_for_delta(carpark(), scalar(1.0), 0.5, 0.0), Error);
  EXPECT_THROW(smallest_epsilon_for_delta(carpark(), scalar(1.0), 0.5, 1.5), Error);
}

// ----- bad input -------------------------------------------------------------

std::string message_of(const std::function<void()>& action) {
  try {
    action();
  } catch (const Error& error) {
    EXPECT_EQ(error.kind(), ErrorKind::bad_input);
    return error.what();
  }
  ADD_FAILURE() << "no mlsr::Error thrown";
  return "";
}

TEST(Similarity, RejectsADViolatingTheOutputCondition) {
  SimilarityInput input = carpark();
  input.D = scalar(0.9);  // C'C = 1 > 0.9
  const std::string message = message_of([&] { quantify_layers(input); });
  EXPECT_NE(message.find("C'C <= D"), std::string::npos) << message;
  EXPECT_NE(message.find("1.11"), std::string::npos) << message;  // the factor 1/0.9
  input.D = scalar(1.0);
  EXPECT_NO_THROW(quantify_layers(input));  // D = C'C exactly is allowed
}

TEST(Similarity, RejectsEpsilonNotDecreasing) {
  const std::string message = message_of([&] { quantify_layers(carpark({0.2, 0.5})); });
  EXPECT_NE(message.find("strictly decreasing"), std::string::npos) << message;
  EXPECT_NE(message.find("layer 2"), std::string::npos) << message;
  EXPECT_NE(message_of([&] { quantify_layers(carpark({0.5, 0.5})); }).find("strictly decreasing"),
            std::string::npos);
  EXPECT_NE(message_of([&] { quantify_layers(carpark({-0.5})); }).find("> 0"), std::string::npos);
  EXPECT_NE(message_of([&] { quantify_layers(carpark({})); }).find("no layers"), std::string::npos);
}

TEST(Similarity, RejectsMalformedMatrices) {
  SimilarityInput input = carpark();
  input.cell_widths = Eigen::VectorXd::Constant(2, 0.1);
  EXPECT_NE(message_of([&] { quantify_layers(input); }).find("cell widths"), std::string::npos);
  input = carpark();
  input.D = (Eigen::Matrix2d() << 1, 0, 0, 1).finished();
  EXPECT_NE(message_of([&] { quantify_layers(input); }).find("D is 2x2"), std::string::npos);
  input = carpark();
  input.D = scalar(-1.0);
  EXPECT_NE(message_of([&] { quantify_layers(input); }).find("positive definite"), std::string::npos);
  input = carpark();
  input.lambda_grid = 0;
  EXPECT_NE(message_of([&] { quantify_layers(input); }).find("lambda_grid"), std::string::npos);
}

TEST(Similarity, UnstableSystemWithTinyEpsilonIsInfeasible) {
  // |a| = 2, ε = 0.01 and cells of 0.1: the deviation alone (0.05) exceeds ε.
  SimilarityInput input = carpark({0.01});
  input.A = scalar(2.0);
  const LayerSimilarity given_d = quantify_layers(input);  // D = 1 given
  EXPECT_EQ(given_d.delta(0, 0), 1.0);
  ASSERT_EQ(given_d.warnings.size(), 1u);
  EXPECT_NE(given_d.warnings[0].find("infeasible"), std::string::npos) << given_d.warnings[0];
  EXPECT_NE(given_d.warnings[0].find("pair (1, 1)"), std::string::npos) << given_d.warnings[0];
  input.D.reset();  // D computed: no D exists at all
  EXPECT_NE(message_of([&] { quantify_layers(input); }).find("no weighting matrix"), std::string::npos);

  // 2-D unstable: one feasible coarse layer, an infeasible fine one.
  SimilarityInput planar = random_system(2, 3, 1.6);
  planar.cell_widths = Eigen::VectorXd::Constant(2, 0.4);
  planar.epsilon = {5.0, 0.02};
  const LayerSimilarity result = quantify_layers(planar);
  EXPECT_EQ(result.delta(1, 1), 1.0);
  EXPECT_EQ(result.delta(0, 1), 1.0);
  EXPECT_FALSE(result.warnings.empty());
}


// ----- mlsr quantify ---------------------------------------------------------

TEST(QuantifyCommand, CarparkJson) {
  const test::CommandResult result =
      test::run_mlsr("quantify " + test::source_path("experiments/carpark1d.toml") + " --json");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json j = nlohmann::json::parse(result.out);  // stdout is one JSON object
  EXPECT_EQ(j["epsilon"].size(), 2u);
  EXPECT_DOUBLE_EQ(j["D"][0][0].get<double>(), 1.0);
  EXPECT_LT(j["delta"][0][0].get<double>(), 1e-4);
  EXPECT_NEAR(j["delta"][0][1].get<double>(), 0.120, 0.002);
  EXPECT_NEAR(j["delta"][1][1].get<double>(), 0.0120, 0.0003);
  EXPECT_LT(j["delta"][1][0].get<double>(), 1e-4);
  EXPECT_NEAR(j["r"][0][1].get<double>(), 0.3016, 1e-3);
  EXPECT_GT(j["lambda"][0][1].get<double>(), 0.0);
  EXPECT_EQ(j["F"][0][1].size(), 1u);      // p = 1 row
  EXPECT_EQ(j["F"][0][1][0].size(), 1u);   // n = 1 column
}

TEST(QuantifyCommand, SweepCsvAndJson) {
  const std::string problem = test::source_path("experiments/carpark1d.toml");
  const test::CommandResult csv = test::run_mlsr(
      "quantify " + problem + " --sweep --csv --sweep-min 0.2 --sweep-max 0.6 --sweep-points 3");
  ASSERT_EQ(csv.exit_code, 0) << csv.err;
  EXPECT_EQ(csv.out.substr(0, csv.out.find('\n')), "epsilon,delta,r,lambda");
  EXPECT_EQ(std::count(csv.out.begin(), csv.out.end(), '\n'), 4);
  const test::CommandResult json =
      test::run_mlsr("quantify " + problem + " --sweep --json --sweep-points 4");
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const nlohmann::json j = nlohmann::json::parse(json.out);
  ASSERT_EQ(j["sweep"]["epsilon"].size(), 4u);
  EXPECT_EQ(j["sweep"]["delta"].size(), 4u);
  // Default range [ε_L/2, 2ε_1]; δ of the self-pair falls as ε grows (closed form).
  EXPECT_NEAR(j["sweep"]["epsilon"][0].get<double>(), 0.0992, 1e-12);
  EXPECT_GE(j["sweep"]["delta"][0].get<double>(), j["sweep"]["delta"][3].get<double>());
}

TEST(QuantifyCommand, BadDIsAClearError) {
  const std::string directory = test::make_temp_dir("quantify_bad_d");
  std::string text = test::read_file(test::source_path("experiments/carpark1d.toml"));
  const std::string given = "D = [[1.0]]";
  ASSERT_NE(text.find(given), std::string::npos);
  text.replace(text.find(given), given.size(), "D = [[0.5]]");
  test::write_file(directory + "/bad.toml", text);
  const test::CommandResult result = test::run_mlsr("quantify " + directory + "/bad.toml --json");
  std::filesystem::remove_all(directory);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(result.out, "");
  // The problem loader or the library refuses it, naming the condition.
  EXPECT_TRUE(result.err.find("C'C <= D") != std::string::npos ||
              result.err.find("CᵀC ⪯ D") != std::string::npos)
      << result.err;
}

TEST(QuantifyCommand, InverseQuery) {
  const test::CommandResult result = test::run_mlsr(
      "quantify " + test::source_path("experiments/carpark1d.toml") + " --inverse-delta 0.12 --json");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json j = nlohmann::json::parse(result.out);
  EXPECT_NEAR(j["epsilon_to"].get<double>(), 0.1984, 2e-3);
  EXPECT_LE(j["delta"].get<double>(), 0.12);
}

}  // namespace
}  // namespace mlsr
