// The feedback interface u = û + K_ij (x − x̂) (SPEC §15): box pairs with K optimised re-checked
// on random points independently of the solver (M = A + B K + Bw F keeps the box, |K e| ≤
// margin, ‖F e‖ ≤ r), a given K on the ellipsoid, Monte-Carlo soundness with feedback (input
// violations 0), power (a K beyond the margin is flagged by the verifier and refused when read
// back), and bad input naming the key.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_box.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

// A double integrator (marginally stable: no δ = 0 box without feedback).
SimilarityInput integrator(FeedbackMode feedback) {
  SimilarityInput s;
  s.A.resize(2, 2);
  s.A << 1.0, 0.1, 0.0, 1.0;
  s.B.resize(2, 1);
  s.B << 0.005, 0.1;
  s.Bw = 0.1 * Eigen::MatrixXd::Identity(2, 2);
  s.C = Eigen::MatrixXd::Identity(2, 2);
  s.cell_widths = Eigen::Vector2d(0.02, 0.02);
  s.shape = RelationShape::box;
  s.box = Eigen::Vector2d(1.0, 1.0);
  s.feedback = feedback;
  s.margin = Eigen::VectorXd::Constant(1, 0.5);
  s.epsilon = {0.1, 0.06};
  return s;
}

TEST(Interface, OptimisedGainKeepsTheBoxOnRandomPointsAndStaysInTheMargin) {
  const SimilarityInput sys = integrator(FeedbackMode::optimised);
  const LayerSimilarity with = quantify_layers(sys);
  SimilarityInput open = sys;
  open.feedback = FeedbackMode::none;
  const LayerSimilarity without = quantify_layers(open);
  ASSERT_EQ(with.K.size(), 2u);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int checked = 0;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      std::printf("pair %d→%d: δ with K %.3g, without %.3g, K = %s\n", i + 1, j + 1, with.delta(i, j),
                  without.delta(i, j), with.K[i][j].size() ? std::to_string(with.K[i][j].norm()).c_str() : "-");
      EXPECT_LE(with.delta(i, j), without.delta(i, j) + 1e-9);
      if (!(with.delta(i, j) < 1.0)) continue;
      const Eigen::MatrixXd& K = with.K[i][j];
      const Eigen::MatrixXd& F = with.F[i][j];
      const Eigen::MatrixXd M = sys.A + sys.B * K + sys.Bw * F;
      const double ei = sys.epsilon[i], ej = sys.epsilon[j];
      for (int s = 0; s < 400; ++s, ++checked) {
        Eigen::Vector2d e(unit(rng), unit(rng));
        if (s < 4) e = Eigen::Vector2d(s & 1 ? 1.0 : -1.0, s & 2 ? 1.0 : -1.0);  // the vertices
        e = (ei * e.array() * with.set.box.array()).matrix();
        EXPECT_LE((K * e).cwiseAbs().maxCoeff(), sys.margin(0) * (1.0 + 1e-12));
        EXPECT_LE((F * e).norm(), with.r(i, j));
        for (int b = 0; b < 4; ++b) {
          const Eigen::Vector2d beta(b & 1 ? 0.01 : -0.01, b & 2 ? 0.01 : -0.01);
          const Eigen::Vector2d next = M * e - beta;
          EXPECT_LE(std::abs(next(0)), ej * with.set.box(0) * (1.0 + 1e-12));
          EXPECT_LE(std::abs(next(1)), ej * with.set.box(1) * (1.0 + 1e-12));
        }
      }
    }
  EXPECT_GT(checked, 1000);
  // For B = (τ²/2, τ) every gain leaves ρ(|A + BK|) ≥ 1 (docs/benchmarks-field.md): the box still
  // needs F, but the gain lowers δ.
  EXPECT_LT(with.delta(0, 0), 0.9 * without.delta(0, 0));
}

// A fully actuated, open-loop unstable 2-D system: the gain alone keeps the box (δ = 0, F = 0).
TEST(Interface, OptimisedGainAloneKeepsTheBoxOfAnUnstableSystem) {
  SimilarityInput sys = integrator(FeedbackMode::optimised);
  sys.A << 1.02, 0.1, 0.0, 1.01;
  sys.B = 0.1 * Eigen::MatrixXd::Identity(2, 2);
  sys.margin = Eigen::Vector2d(0.5, 0.5);
  const LayerSimilarity with = quantify_layers(sys);
  SimilarityInput open = sys;
  open.feedback = FeedbackMode::none;
  const LayerSimilarity without = quantify_layers(open);
  EXPECT_EQ(with.delta(0, 0), delta_from_r(0.0));
  EXPECT_EQ(with.F[0][0].norm(), 0.0);
  EXPECT_GT(without.delta(0, 0), 0.01);
  const Eigen::MatrixXd M = sys.A + sys.B * with.K[0][0];
  // Exact check: Σ_l |M_kl| ε w_l + g_k/2 ≤ ε w_k and Σ_l |K_ml| ε w_l ≤ margin_m, row by row.
  for (int k = 0; k < 2; ++k) {
    EXPECT_LE(0.1 * M.row(k).cwiseAbs().dot(with.set.box) + 0.01, 0.1 * with.set.box(k) * (1.0 + 1e-12));
    EXPECT_LE(0.1 * with.K[0][0].row(k).cwiseAbs().dot(with.set.box), 0.5 * (1.0 + 1e-12));
  }
}

TEST(Interface, GivenGainIsTheClosedLoopAndItsExcursionIsChecked) {
  SimilarityInput sys = integrator(FeedbackMode::given);
  sys.K = Eigen::RowVector2d(-2.0, -5.0);  // excursion on ε_1 S: 0.1·(2 + 5) = 0.7 > 0.5
  const LayerSimilarity far = quantify_layers(sys);
  EXPECT_EQ(far.delta(0, 0), 1.0);
  EXPECT_EQ(far.delta(0, 1), 1.0);
  ASSERT_FALSE(far.warnings.empty());
  EXPECT_NE(far.warnings.back().find("interface.margin"), std::string::npos) << far.warnings.back();
  EXPECT_LT(far.delta(1, 1), 1.0);  // layer 2: 0.06·7 = 0.42 ≤ 0.5
  EXPECT_EQ(far.K[0][0].norm(), 0.0);
  EXPECT_EQ(far.K[1][1], sys.K);
  // The closed loop A + B K is what is quantified: the same as u = û on that A.
  SimilarityInput closed = sys;
  closed.A = sys.A + sys.B * sys.K;
  closed.feedback = FeedbackMode::none;
  EXPECT_NEAR(quantify_layers(closed).delta(1, 1), far.delta(1, 1), 1e-15);
  // The ellipsoid with an optimised gain refuses a given D, naming the keys.
  SimilarityInput e = integrator(FeedbackMode::optimised);
  e.shape = RelationShape::ellipsoid;
  e.box.reset();
  e.D = Eigen::Matrix2d::Identity();
  try {
    quantify_layers(e);
    ADD_FAILURE() << "accepted";
  } catch (const Error& error) {
    EXPECT_NE(std::string(error.what()).find("[similarity] D"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("feedback = \"given\""), std::string::npos) << error.what();
  }
}

// feedback = "optimised" with the ellipsoid (X = ε² D⁻¹, Y = K X; invariant_ellipsoid.hpp): on the
// double integrator layer 1's self-pair gets δ ≈ 0 with F ≈ 0, checked here without the solver:
// random points of R_1 (boundary included) and every deviation vertex map into R_1 under
// A + B K, and |K e| ≤ margin on R_1 (the closed form ε √(K D⁻¹ Kᵀ) and sampled boundary points).
TEST(Interface, OptimisedEllipsoidGainKeepsTheEllipsoidIndependentOfTheSolver) {
  SimilarityInput sys = integrator(FeedbackMode::optimised);
  sys.shape = RelationShape::ellipsoid;
  sys.box.reset();
  // The smallest ε of a doubling sequence whose self-pair has δ ≈ 0 (the warning names the radius).
  LayerSimilarity with;
  double eps = 0.05;
  for (; eps < 2.0; eps *= 2.0) {
    sys.epsilon = {eps};
    with = quantify_layers(sys);
    if (with.delta(0, 0) < 1e-6) break;
  }
  ASSERT_LT(eps, 2.0) << "no ε up to 1.6 with δ ≈ 0";
  SimilarityInput open = sys;
  open.feedback = FeedbackMode::none;
  const LayerSimilarity without = quantify_layers(open);
  std::printf("double integrator ellipsoid ε = %g: δ_11 %.3g with the optimised K, %.3g with u = û (%s)\n", eps,
              with.delta(0, 0), without.delta(0, 0), with.warnings.empty() ? "" : with.warnings.front().c_str());
  ASSERT_EQ(with.K.size(), 1u);
  EXPECT_GT(without.delta(0, 0), 1e-3);  // the gain is what helps
  const Eigen::MatrixXd& K = with.K[0][0];
  const Eigen::MatrixXd& D = with.set.D;
  EXPECT_LE(eps * std::sqrt((K * D.inverse() * K.transpose())(0, 0)), 0.5);
  const Eigen::MatrixXd M = sys.A + sys.B * K;  // F ≈ 0: check the gain alone
  const Eigen::LLT<Eigen::MatrixXd> llt(D);
  const Eigen::MatrixXd L_inv_t = Eigen::MatrixXd(llt.matrixU()).inverse();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  double worst = 0.0, excursion = 0.0;
  for (int s = 0; s < 20000; ++s) {
    const Eigen::Vector2d direction(normal(rng), normal(rng));
    const double radius = s % 2 ? 1.0 : std::sqrt(std::abs(normal(rng)) / 3.0);
    const Eigen::Vector2d x = eps * std::min(radius, 1.0) * (L_inv_t * direction.normalized());
    excursion = std::max(excursion, std::abs((K * x)(0)));
    for (const double b0 : {-0.01, 0.01})
      for (const double b1 : {-0.01, 0.01}) {
        const Eigen::Vector2d next = M * x - Eigen::Vector2d(b0, b1);
        worst = std::max(worst, std::sqrt(next.dot(D * next)) / eps);
      }
  }
  EXPECT_LE(worst, 1.0 + 1e-6);
  EXPECT_GT(worst, 0.5);  // the samples reach the boundary region: the test can fail
  EXPECT_LE(excursion, 0.5);
  // Power: the same K scaled up leaves the margin: the given path refuses the layer (δ = 1).
  SimilarityInput too_fast = sys;
  too_fast.feedback = FeedbackMode::given;
  too_fast.K = K * (0.5 / excursion) * 1.5;
  too_fast.D = D;
  EXPECT_EQ(quantify_layers(too_fast).delta(0, 0), 1.0);
  // The trade-off sweep (mlsr quantify --sweep, mlsr run's figure) goes through the interface too.
  const std::vector<SweepPoint> sweep = sweep_self_pair(sys, {eps});
  ASSERT_EQ(sweep.size(), 1u);
  EXPECT_EQ(sweep[0].delta, with.delta(0, 0));
}

// A 1-D open-loop unstable system, x⁺ = 1.05 x + 0.5 u + 0.2 w, driven from −1 into [1.2, 1.8]
// (the policy uses the largest input most of the way): with u = û every relation pays δ each
// step; with the interface the box is kept with δ = 0.
std::string unstable_problem(const std::string& interface) {
  return R"(name = "unstable1d"
[model]
A = [[1.05]]
B = [[0.5]]
C = [[1.0]]
Bw = [[0.2]]
[state_space]
lower = [-2.0]
upper = [2.0]
cells = [400]
[inputs]
lower = [-1.0]
upper = [1.0]
points = [11]
[spec]
formula = "safe U goal"
[spec.regions.safe]
lower = [-1.9]
upper = [1.9]
[spec.regions.goal]
lower = [1.2]
upper = [1.8]
[[layers]]
epsilon = 0.05
[similarity]
shape = "box"
)" + interface + R"(
[synthesis]
initial_state = [-1.0]
)";
}

TEST(Interface, FeedbackIsSoundByMonteCarloWithoutInputViolations) {
  const PolicyTable with = make_policy_table(synthesize(parse_problem(
      unstable_problem("[interface]\nfeedback = \"optimised\"\nmargin = [0.2]"), "unstable1d_feedback.toml")));
  const PolicyTable without = make_policy_table(synthesize(parse_problem(unstable_problem(""), "unstable1d.toml")));
  ASSERT_EQ(with.K.size(), 1u);
  EXPECT_LT(with.K[0](0, 0), 0.0);
  EXPECT_EQ(with.delta(0, 0), delta_from_r(0.0));
  EXPECT_GT(without.delta(0, 0), 0.0);
  EXPECT_NEAR(with.inputs.col(0).maxCoeff(), 0.8, 1e-12);  // Û on [−1 + 0.2, 1 − 0.2]
  const auto at = [](const PolicyTable& t) { return summarize_policy(t).at_initial_state->lower_bound; };
  std::printf("unstable1d: bound at x0 %.4f with feedback, %.4f without\n", at(with), at(without));
  EXPECT_GT(at(with), at(without));
  const VerifyResult r = verify_policy(with, test::soundness_verify_options(20, 5, 1000));
  test::expect_states_pass(r, "unstable1d with feedback");
  test::expect_sound_verification(with, r, "unstable1d with feedback");
  EXPECT_EQ(r.exits.input_violations, 0);
  EXPECT_TRUE(r.inputs_sound);
  EXPECT_GT(r.exits.steps[0], 10000);
  // Power: the same policy with no reserve (U = Û's box, so that K's excursion exceeds the
  // margin 0): the applied inputs leave U and the verifier fails.
  PolicyTable no_margin = with;
  no_margin.input_lower(0) = with.inputs.col(0).minCoeff();
  no_margin.input_upper(0) = with.inputs.col(0).maxCoeff();
  const VerifyResult p = verify_policy(no_margin, test::soundness_verify_options(20, 5, 1000));
  std::printf("no margin: %lld input violations in %lld steps\n", static_cast<long long>(p.exits.input_violations),
              static_cast<long long>(p.exits.total_steps));
  EXPECT_GT(p.exits.input_violations, 0);
  EXPECT_FALSE(p.inputs_sound);
  EXPECT_FALSE(p.pass);
  // A K far beyond the margin is refused when the policy file is read back, naming /layers/K.
  PolicyTable strong = with;
  strong.K[0] *= 100.0;
  const std::string path = test::make_temp_dir("interface") + "/strong.h5";
  write_policy_file(path, strong);
  try {
    read_policy_file(path);
    ADD_FAILURE() << "accepted a K beyond the margin";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/layers/K"), std::string::npos) << e.what();
  }
  write_policy_file(path, with);
  const PolicyTable back = read_policy_file(path);
  EXPECT_EQ(back.K[0], with.K[0]);
  EXPECT_EQ(back.input_margin, with.input_margin);
  EXPECT_EQ(back.input_lower(0), -1.0);
}

void expect_error(const std::string& interface, const std::string& key, const std::string& what) {
  try {
    parse_problem(unstable_problem(interface), "bad.toml");
    ADD_FAILURE() << "accepted: " << interface;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(key), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  }
}

TEST(Interface, BadInputIsAClearError) {
  expect_error("[interface]\nfeedback = \"optimised\"\nmargin = [1.0]", "interface.margin", "half the input range");
  expect_error("[interface]\nfeedback = \"optimised\"\nmargin = [0.0]", "interface.margin", "0 < margin");
  expect_error("[interface]\nfeedback = \"optimised\"\nmargin = [0.1, 0.1]", "interface.margin", "expected 1");
  expect_error("[interface]\nfeedback = \"optimised\"", "interface.feedback", "margin");
  expect_error("[interface]\nmargin = [0.1]", "interface.margin", "without feedback");
  expect_error("[interface]\nK = [[-0.1]]", "interface.K", "without feedback = \"given\"");
  expect_error("[interface]\nfeedback = \"optimised\"\nK = [[-0.1]]\nmargin = [0.1]", "interface.K", "without feedback");
  expect_error("[interface]\nfeedback = \"given\"\nK = [[-0.1, 0.2]]\nmargin = [0.1]", "interface.K", "m×n");
  expect_error("[interface]\nfeedback = \"given\"\nmargin = [0.1]", "interface.feedback", "without K");
  expect_error("[interface]\nfeedback = \"always\"", "interface.feedback", "\"optimised\"");
  const Problem p = parse_problem(unstable_problem("[interface]\nfeedback = \"given\"\nK = [[-0.1]]\nmargin = [0.25]"), "ok.toml");
  EXPECT_EQ(p.interface.feedback, FeedbackMode::given);
  EXPECT_EQ(p.input_space.lower(0), -0.75);
  EXPECT_EQ(p.interface.actuator.upper(0), 1.0);
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

// The command line names the relation and the interface and reports the input violations.
TEST(Interface, CommandLineReportsShapeGainAndInputViolations) {
  const std::string problem = test::source_path("experiments/unstable1d.toml");
  const auto quantify = test::run_mlsr("quantify " + problem + " --json");
  ASSERT_EQ(quantify.exit_code, 0) << quantify.err;
  const auto q = nlohmann::json::parse(quantify.out);
  EXPECT_EQ(q["shape"], "box");
  EXPECT_EQ(q["box"].size(), 1u);
  EXPECT_TRUE(q["D"].is_null());
  EXPECT_LT(q["K"][0][0][0][0].get<double>(), 0.0);
  EXPECT_EQ(q["margin"][0].get<double>(), 0.2);
  const auto info = test::run_mlsr("info " + problem);
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_NE(info.out.find("relation     box"), std::string::npos) << info.out;
  EXPECT_NE(info.out.find("K_ij optimised"), std::string::npos) << info.out;
  const std::string dir = test::make_temp_dir("interface_cli");
  ASSERT_EQ(test::run_mlsr("synth " + problem + " -o " + dir + "/p.h5").exit_code, 0);
  const auto verify = test::run_mlsr("verify " + dir + "/p.h5 --samples 200 --json");
  ASSERT_EQ(verify.exit_code, 0) << verify.err;
  const auto v = nlohmann::json::parse(verify.out);
  EXPECT_EQ(v["input_violations"], 0);
  EXPECT_EQ(v["inputs_sound"], true);
  EXPECT_EQ(v["pass"], true);
  const auto ellipsoid = nlohmann::json::parse(
      test::run_mlsr("quantify " + test::source_path("experiments/carpark1d.toml") + " --json").out);
  EXPECT_EQ(ellipsoid["shape"], "ellipsoid");
  EXPECT_FALSE(ellipsoid.contains("K"));
}

}  // namespace
}  // namespace mlsr
