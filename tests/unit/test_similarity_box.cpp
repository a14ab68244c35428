// Box relations (synth/relation/similarity_box.hpp, SPEC §15): invariance re-checked on random points
// independently of the solver and of check_box_pair, the 1-D coincidence with the ellipsoid,
// the default box, infeasible pairs, the re-check's power, and bad input in the problem file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "common/core/error.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_box.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

Eigen::MatrixXd scalar(double value) { return Eigen::MatrixXd::Constant(1, 1, value); }

SimilarityInput carpark_box(std::vector<double> epsilon = {0.5, 0.1984}) {
  SimilarityInput input;
  input.A = scalar(0.9);
  input.Bw = scalar(1.0);
  input.C = scalar(1.0);
  input.cell_widths = Eigen::VectorXd::Constant(1, 0.1);
  input.epsilon = std::move(epsilon);
  input.shape = RelationShape::box;
  return input;
}

// Random points of ε_i S (all vertices, random faces and interior points) and random
// deviation vertices β: M e − β ∈ ε_j S, ‖F e‖ ≤ r. Returns the number of points checked.
int expect_box_invariance(const SimilarityInput& sys, const Eigen::VectorXd& w, double eps_i, double eps_j,
                          const PairSimilarity& pair, std::mt19937_64& rng) {
  const Eigen::Index n = sys.A.rows();
  const Eigen::MatrixXd M = sys.A + sys.Bw * pair.F;
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::bernoulli_distribution coin(0.5);
  auto check = [&](const Eigen::VectorXd& e) {
    for (int b = 0; b < 8; ++b) {
      Eigen::VectorXd beta(n);
      for (Eigen::Index k = 0; k < n; ++k) beta(k) = (coin(rng) ? 0.5 : -0.5) * sys.cell_widths(k);
      const Eigen::VectorXd next = M * e - beta;
      for (Eigen::Index k = 0; k < n; ++k)
        EXPECT_LE(std::abs(next(k)), eps_j * w(k) * (1.0 + 1e-12)) << "axis " << k << " from e = " << e.transpose();
    }
    EXPECT_LE((pair.F * e).norm(), pair.r) << "‖F e‖ at e = " << e.transpose();
  };
  int points = 0;
  for (std::int64_t v = 0; v < (std::int64_t{1} << n); ++v, ++points) {
    Eigen::VectorXd e(n);
    for (Eigen::Index k = 0; k < n; ++k) e(k) = ((v >> k) & 1 ? 1.0 : -1.0) * eps_i * w(k);
    check(e);
  }
  for (int s = 0; s < 300; ++s, ++points) {
    Eigen::VectorXd e(n);
    for (Eigen::Index k = 0; k < n; ++k) e(k) = unit(rng) * eps_i * w(k);
    if (s % 3 == 0) e(s % n) = (coin(rng) ? 1.0 : -1.0) * eps_i * w(s % n);  // a face
    check(e);
  }
  return points;
}

TEST(SimilarityBox, InvarianceHoldsOnRandomPointsIndependentOfTheSolver) {
  std::mt19937_64 rng(20261220);
  std::uniform_real_distribution<double> entry(-0.6, 0.6);
  int pairs_with_gain = 0, checked_pairs = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const Eigen::Index n = 2 + trial % 2;
    SimilarityInput sys;
    sys.A = Eigen::MatrixXd::Identity(n, n) * 0.95;
    for (Eigen::Index a = 0; a < n; ++a)
      for (Eigen::Index b = 0; b < n; ++b)
        if (a != b) sys.A(a, b) = 0.15 * entry(rng);
    sys.Bw = Eigen::MatrixXd::Identity(n, n);
    for (Eigen::Index a = 0; a < n; ++a) sys.Bw(a, a) = 0.5 + std::abs(entry(rng));
    sys.C = Eigen::MatrixXd::Identity(1, n);
    sys.cell_widths = Eigen::VectorXd::Constant(n, 0.2);
    sys.shape = RelationShape::box;
    const Eigen::VectorXd w = box_widths(sys);
    const double scale = output_condition_ratio(sys.C, ErrorSet::box_set(w));
    EXPECT_LE(scale, 1.0 + 1e-12);
    // Layer 1 at 0.9 × the default box's own ε (so that the gain must work), layer 2 finer.
    const double own = (sys.cell_widths(0) / 2.0) / w(0);  // ≥ this for the deviation alone
    sys.epsilon = {6.0 * own, 4.0 * own};
    const LayerSimilarity layers = quantify_box_layers(sys);
    ASSERT_EQ(layers.set.shape, RelationShape::box);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
        PairSimilarity pair;
        pair.F = layers.F[i][j];
        pair.r = layers.r(i, j);
        pair.feasible = layers.delta(i, j) < 1.0;
        if (!pair.feasible) continue;
        ++checked_pairs;
        if (pair.F.norm() > 0.0) ++pairs_with_gain;
        EXPECT_GT(expect_box_invariance(sys, layers.set.box, sys.epsilon[i], sys.epsilon[j], pair, rng), 300);
        EXPECT_NEAR(layers.delta(i, j), delta_from_r(pair.r), 1e-15);
      }
  }
  EXPECT_GT(checked_pairs, 10);
  EXPECT_GT(pairs_with_gain, 3) << "the SDP's gains must be exercised, not only F = 0";
}

TEST(SimilarityBox, DefaultBoxIsTheInvariantBoxOfTheSelfPair) {
  SimilarityInput sys = carpark_box();
  const Eigen::VectorXd w = box_widths(sys);
  ASSERT_EQ(w.size(), 1);
  EXPECT_NEAR(w(0), 1.0, 1e-12);  // (1 − 0.9)⁻¹ 0.05 = 0.5, normalised by |C| w = 1
  // The smallest invariant box with F = 0 is ε = 0.5: δ = 0 there, not below.
  const PairSimilarity at = quantify_box_pair(sys, w, 0.5 * (1 + 1e-9), 0.5 * (1 + 1e-9));
  ASSERT_TRUE(at.feasible);
  EXPECT_EQ(at.r, 0.0);
  const PairSimilarity below = quantify_box_pair(sys, w, 0.45, 0.45);
  ASSERT_TRUE(below.feasible);
  EXPECT_GT(below.r, 0.0);
  // 2-D coupled: w solves w = |A| w + g/2 before normalisation.
  SimilarityInput two;
  two.A.resize(2, 2);
  two.A << 0.8, 0.1, -0.2, 0.7;
  two.Bw = Eigen::MatrixXd::Identity(2, 2);
  two.C = Eigen::MatrixXd::Identity(2, 2);
  two.cell_widths = Eigen::Vector2d(0.2, 0.4);
  two.shape = RelationShape::box;
  const Eigen::VectorXd v = box_widths(two);
  EXPECT_NEAR(v.maxCoeff(), 1.0, 1e-12);  // normalised with C = I
  // v·s is the fixed point of w = |A| w + g/2, s its largest entry (the normalisation).
  const double s = ((Eigen::Matrix2d::Identity() - two.A.cwiseAbs()).inverse() * two.cell_widths / 2.0).maxCoeff();
  EXPECT_LT(((two.A.cwiseAbs() * v * s + two.cell_widths / 2.0) - v * s).norm(), 1e-12);
  // So ε = s keeps the box with F = 0 (δ = 0).
  const PairSimilarity self = quantify_box_pair(two, v, s * (1 + 1e-9), s * (1 + 1e-9));
  ASSERT_TRUE(self.feasible);
  EXPECT_EQ(self.r, 0.0);
}

TEST(SimilarityBox, BoxAndEllipsoidCoincideInOneDimension) {
  SimilarityInput ellipsoid = carpark_box();
  ellipsoid.shape = RelationShape::ellipsoid;
  ellipsoid.D = scalar(1.0);
  const LayerSimilarity e = quantify_layers(ellipsoid);
  const LayerSimilarity b = quantify_layers(carpark_box());
  ASSERT_EQ(b.set.shape, RelationShape::box);
  EXPECT_NEAR(b.set.box(0), 1.0, 1e-12);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(b.delta(i, j), e.delta(i, j), 2e-5) << i << "→" << j;
  EXPECT_NEAR(b.delta(0, 1), 0.12, 0.01);  // the paper's δ_12
}

TEST(SimilarityBox, BoxAndEllipsoidSynthesesCoincideInOneDimension) {
  const std::string text = test::read_file(test::source_path("experiments/carpark1d.toml"));
  const std::string key = "[similarity]\nD = [[1.0]]";
  ASSERT_NE(text.find(key), std::string::npos);
  std::string box_text = text;
  box_text.replace(box_text.find(key), key.size(), "[similarity]\nshape = \"box\"");
  const PolicyTable e = make_policy_table(synthesize(parse_problem(text, "carpark1d.toml")));
  const PolicyTable b = make_policy_table(synthesize(parse_problem(box_text, "carpark1d_box.toml")));
  ASSERT_EQ(b.set.shape, RelationShape::box);
  ASSERT_EQ(e.value.size(), b.value.size());
  EXPECT_EQ(e.epsilon, b.epsilon);
  double worst = 0.0;
  for (size_t k = 0; k < e.value.size(); ++k) worst = std::max(worst, std::abs(e.value[k] - b.value[k]));
  EXPECT_LT(worst, 1e-4);
  double worst_initial = 0.0;
  for (size_t k = 0; k < e.initial_lower_bound.size(); ++k)
    worst_initial = std::max(worst_initial, std::abs(e.initial_lower_bound[k] - b.initial_lower_bound[k]));
  EXPECT_LT(worst_initial, 1e-4);
  EXPECT_GT(*std::max_element(b.initial_lower_bound.begin(), b.initial_lower_bound.end()), 0.5);
}

TEST(SimilarityBox, InfeasiblePairHasDeltaOneAndAWarning) {
  SimilarityInput sys = carpark_box({0.5, 0.04});  // g/2 = 0.05 > 0.04·w
  const LayerSimilarity layers = quantify_box_layers(sys);
  EXPECT_EQ(layers.delta(0, 1), 1.0);
  EXPECT_EQ(layers.delta(1, 1), 1.0);
  EXPECT_TRUE(std::isinf(layers.r(0, 1)));
  EXPECT_LT(layers.delta(0, 0), 1e-8);  // ε_1 = 0.5 is exactly the invariant box: a tiny F
  ASSERT_FALSE(layers.warnings.empty());
  EXPECT_NE(layers.warnings.front().find("infeasible"), std::string::npos);
  EXPECT_NE(layers.warnings.front().find("delta = 1"), std::string::npos);
}

TEST(SimilarityBox, ReCheckRejectsAWrongGainOrRadius) {
  SimilarityInput sys = carpark_box();
  const Eigen::VectorXd w = box_widths(sys);
  const PairSimilarity pair = quantify_box_pair(sys, w, 0.5, 0.1984);
  ASSERT_TRUE(pair.feasible);
  EXPECT_TRUE(check_box_pair(sys, w, 0.5, 0.1984, pair.F, pair.r).passed);
  EXPECT_FALSE(check_box_pair(sys, w, 0.5, 0.1984, pair.F, pair.r * 0.99).passed);                // r too small
  EXPECT_FALSE(check_box_pair(sys, w, 0.5, 0.1984, pair.F * 0.9, pair.r).passed);                 // gain too weak
  EXPECT_FALSE(check_box_pair(sys, w, 0.5, 0.1984, Eigen::MatrixXd::Zero(1, 1), pair.r).passed);  // no gain
  EXPECT_FALSE(check_box_pair(sys, w, 0.5, 0.1984, Eigen::MatrixXd::Zero(2, 1), pair.r).passed);  // shape
}

// ----- policy file --------------------------------------------------------------

void expect_read_error(const PolicyTable& t, const std::string& dataset, const std::string& what) {
  const std::string path = test::make_temp_dir("relation_policy") + "/policy.h5";
  write_policy_file(path, t);
  try {
    read_policy_file(path);
    ADD_FAILURE() << "accepted a policy with a damaged " << dataset;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(dataset), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  }
}

TEST(SimilarityBox, PolicyFileHoldsTheShapeAndIsValidatedOnReading) {
  std::string text = test::read_file(test::source_path("experiments/carpark1d_layer2.toml"));
  const std::string key = "[similarity]\nD = [[1.0]]";
  ASSERT_NE(text.find(key), std::string::npos);
  text.replace(text.find(key), key.size(), "[similarity]\nshape = \"box\"");
  const PolicyTable t = make_policy_table(synthesize(parse_problem(text, "carpark1d_layer2_box.toml")));
  const std::string path = test::make_temp_dir("relation_policy") + "/policy.h5";
  write_policy_file(path, t);
  const PolicyTable back = read_policy_file(path);
  EXPECT_EQ(back.set.shape, RelationShape::box);
  EXPECT_EQ(back.set.box, t.set.box);
  EXPECT_EQ(back.set.D.size(), 0);
  EXPECT_EQ(back.value, t.value);
  PolicyTable bad = t;
  bad.set.box(0) = -1.0;
  expect_read_error(bad, "/layers/box", "");
  bad.set.box(0) = 3.0;  // |C| w = 3 > 1
  expect_read_error(bad, "/layers/box", "Σ_l |C_kl| w_l ≤ 1");
  // The ellipsoid's D is checked too: C'C ⪯ D, positive definite.
  const PolicyTable e = make_policy_table(synthesize(load_problem(test::source_path("experiments/carpark1d_layer2.toml"))));
  PolicyTable bad_d = e;
  bad_d.set.D(0, 0) = 0.5;
  expect_read_error(bad_d, "/layers/D", "CᵀC ⪯ D");
  bad_d.set.D(0, 0) = -1.0;
  expect_read_error(bad_d, "/layers/D", "positive definite");
  const PolicyTable e_back = [&] {
    const std::string p = test::make_temp_dir("relation_policy") + "/e.h5";
    write_policy_file(p, e);
    return read_policy_file(p);
  }();
  EXPECT_EQ(e_back.set.shape, RelationShape::ellipsoid);
  EXPECT_EQ(e_back.set.D, e.set.D);
}

// ----- problem file ------------------------------------------------------------

std::string carpark_with(const std::string& similarity) {
  std::string text = test::read_file(test::source_path("experiments/carpark1d.toml"));
  const std::string key = "[similarity]\nD = [[1.0]]";
  text.replace(text.find(key), key.size(), similarity);
  return text;
}

void expect_problem_error(const std::string& similarity, const std::string& key, const std::string& what) {
  try {
    parse_problem(carpark_with(similarity), "box.toml");
    ADD_FAILURE() << "accepted: " << similarity;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(key), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  }
}

TEST(SimilarityBox, BadInputIsAClearError) {
  expect_problem_error("[similarity]\nshape = \"round\"", "similarity.shape", "\"box\"");
  expect_problem_error("[similarity]\nshape = \"box\"\nbox = [0.0]", "similarity.box", "w_k > 0");
  expect_problem_error("[similarity]\nshape = \"box\"\nbox = [-1.0]", "similarity.box", "w_k > 0");
  expect_problem_error("[similarity]\nshape = \"box\"\nbox = [1.0, 1.0]", "similarity.box", "expected 1");
  expect_problem_error("[similarity]\nshape = \"box\"\nbox = [2.0]", "similarity.box", "Σ_l |C_kl| w_l ≤ 1");
  expect_problem_error("[similarity]\nbox = [1.0]", "similarity.box", "without shape = \"box\"");
  expect_problem_error("[similarity]\nshape = \"box\"\nD = [[1.0]]", "similarity.D", "shape = \"box\"");
  const Problem p = parse_problem(carpark_with("[similarity]\nshape = \"box\"\nbox = [0.5]"), "box.toml");
  EXPECT_EQ(p.similarity_shape, RelationShape::box);
  ASSERT_TRUE(p.similarity_box.has_value());
  EXPECT_EQ((*p.similarity_box)(0), 0.5);
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

// The experiment files of issue 24 parse with the relation and interface their headers state.
TEST(SimilarityBox, ExperimentFilesOfIssue24Parse) {
  struct Expected {
    const char* file;
    RelationShape shape;
    FeedbackMode feedback;
  };
  for (const Expected& e : {Expected{"experiments/unstable1d.toml", RelationShape::box, FeedbackMode::optimised},
                            Expected{"experiments/unstable1d_open.toml", RelationShape::box, FeedbackMode::none},
                            Expected{"experiments/benchmarks/bas4d_box.toml", RelationShape::box, FeedbackMode::none},
                            Expected{"experiments/benchmarks/bas4d_imdp_reading.toml", RelationShape::box, FeedbackMode::none},
                            Expected{"experiments/benchmarks/bas4d_imdp_reading_10.toml", RelationShape::box, FeedbackMode::none},
                            Expected{"experiments/benchmarks/integrator_chain_2_feedback.toml", RelationShape::ellipsoid,
                                     FeedbackMode::given},
                            Expected{"experiments/benchmarks/integrator_chain_3_feedback.toml", RelationShape::ellipsoid,
                                     FeedbackMode::given}}) {
    const Problem p = load_problem(test::source_path(e.file));
    EXPECT_EQ(p.similarity_shape, e.shape) << e.file;
    EXPECT_EQ(p.interface.feedback, e.feedback) << e.file;
    if (e.feedback != FeedbackMode::none) {
      // Û lies in U shrunk by the margin.
      EXPECT_EQ(p.input_space.upper(0), p.interface.actuator.upper(0) - p.interface.margin(0)) << e.file;
    }
  }
}

}  // namespace
}  // namespace mlsr
