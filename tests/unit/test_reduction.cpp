// The reduced-order relation (SPEC §12): the reduced model, the relation's numbers checked
// against independent truth (exactly reducible systems, sampled invariance, Monte-Carlo
// truncation), composition with the grid layers, the policy file's /reduction group, the
// input box, and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "common/core/error.hpp"
#include "common/files/hdf5_io.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/reduction/reduction.hpp"
#include "plots/policy_view.hpp"
#include "support/test_support.hpp"
#include "synth/search/layer_search.hpp"
#include "synth/relation/reduced_relation.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

// A 3-D system whose span(e1, e2) is A-invariant, with x3 noiseless and B in the span:
// exactly reducible to (x1, x2) with c = 0 (a3 = 0). `b3` and `bw3` break it on purpose.
std::string exact_problem(double b3 = 0.0, double bw3 = 0.0, const std::string& extra_reduction = "",
                          const std::string& projection = "[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]") {
  return R"(
name = "exact3d"
[model]
A = [[0.8, 0.1, 0.3], [0.0, 0.7, 0.2], [0.0, 0.0, 0.5]]
B = [[0.5], [0.3], [)" + std::to_string(b3) + R"(]]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
Bw = [[0.4, 0.0], [0.0, 0.4], [)" + std::to_string(bw3) + R"(, 0.0]]
[reduction]
projection = )" + projection + "\n" + extra_reduction + R"(
[state_space]
lower = [-4.0, -4.0]
upper = [4.0, 4.0]
cells = [24, 24]
[inputs]
lower = [-1.0]
upper = [1.0]
points = [5]
[spec]
formula = "!bad U goal"
[spec.regions.goal]
lower = [1.0, 1.0]
upper = [3.0, 3.0]
[spec.regions.bad]
lower = [-4.0, 2.0]
upper = [0.0, 4.0]
[[layers]]
epsilon = 0.3
[synthesis]
initial_state = [-1.0, -1.0, 0.0]
[verify]
samples = 500
horizon = 200
initial_states = [[-1.0, -1.0, 0.0], [0.0, 0.5, 0.0], [2.0, -2.0, 0.0]]
)";
}

// The same problem on the reduced model alone (A_r = P⁺AP, B_r, C_r, Bw_r).
std::string reduced_alone_problem() {
  return R"(
name = "exact2d"
[model]
A = [[0.8, 0.1], [0.0, 0.7]]
B = [[0.5], [0.3]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.4, 0.0], [0.0, 0.4]]
[state_space]
lower = [-4.0, -4.0]
upper = [4.0, 4.0]
cells = [24, 24]
[inputs]
lower = [-1.0]
upper = [1.0]
points = [5]
[spec]
formula = "!bad U goal"
[spec.regions.goal]
lower = [1.0, 1.0]
upper = [3.0, 3.0]
[spec.regions.bad]
lower = [-4.0, 2.0]
upper = [0.0, 4.0]
[[layers]]
epsilon = 0.3
)";
}

ReducedModel model_of(const Problem& p) {
  return make_reduced_model(p.model, *p.reduction, p.input_space, p.source_path);
}

TEST(Reduction, ReducedModelMatchesTheFormulas) {
  const Problem p = parse_problem(exact_problem(0.2, 0.1, "offset = [0.5, -0.5, 1.0]"));
  const ReducedModel m = model_of(p);
  Eigen::MatrixXd A(3, 3);
  A << 0.8, 0.1, 0.3, 0.0, 0.7, 0.2, 0.0, 0.0, 0.5;
  EXPECT_LT((m.A_r - A.topLeftCorner(2, 2)).norm(), 1e-15);
  EXPECT_LT((m.P_pinv * m.P - Eigen::MatrixXd::Identity(2, 2)).norm(), 1e-15);
  // a_r = P⁺(a + Ac − c) with a = 0.
  const Eigen::Vector3d c(0.5, -0.5, 1.0);
  const Eigen::Vector3d ac = A * c - c;
  EXPECT_NEAR(m.a_r(0), ac(0), 1e-15);
  EXPECT_NEAR(m.a_r(1), ac(1), 1e-15);
  EXPECT_NEAR(m.output_offset(0), 0.5, 1e-15);
  EXPECT_NEAR(m.output_offset(1), -0.5, 1e-15);
  EXPECT_NEAR(m.input_mismatch(2, 0), 0.2, 1e-15);
  EXPECT_NEAR(m.truncated_noise(2, 0), 0.1, 1e-15);
  EXPECT_LT((m.noise_factor * m.noise_factor.transpose() - m.Bw_r * m.Bw_r.transpose()).norm(), 1e-15);
}

TEST(Reduction, ExactlyReducibleGivesZeroEpsilonAndDeltaAndTheReducedSynthesis) {
  const Problem p = parse_problem(exact_problem());
  const ReducedModel m = model_of(p);
  EXPECT_EQ(m.truncated_noise.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(m.state_mismatch.cwiseAbs().maxCoeff(), 0.0);  // AP + BQ = PA_r, Q = 0
  EXPECT_EQ(m.Q.cwiseAbs().maxCoeff(), 0.0);
  const Synthesis reduced = synthesize(p);
  ASSERT_TRUE(reduced.reduction.has_value());
  EXPECT_EQ(reduced.reduction->relation.epsilon, 0.0);
  EXPECT_EQ(reduced.reduction->relation.delta, 0.0);
  const Synthesis alone = synthesize(parse_problem(reduced_alone_problem()));
  ASSERT_EQ(reduced.dp.value.size(), alone.dp.value.size());
  double worst = 0.0;
  for (size_t k = 0; k < alone.dp.value.size(); ++k) worst = std::max(worst, std::abs(reduced.dp.value[k] - alone.dp.value[k]));
  // Equal up to rounding: the grid's noise factor is S_r = chol(Bw_r Bw_rᵀ), not Bw_r itself.
  EXPECT_LE(worst, 1e-9);
  EXPECT_EQ(reduced.dp.input, alone.dp.input);
  EXPECT_GT(*std::max_element(alone.dp.value.begin(), alone.dp.value.end()), 0.5);  // not vacuous
}

TEST(Reduction, InputMismatchOnlyGivesZeroDeltaAndAnEpsilonThatBoundsSimulatedErrors) {
  const Problem p = parse_problem(exact_problem(0.2));
  const ReducedModel m = model_of(p);
  const Box x_box{Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4)};
  const ReducedRelation rel = quantify_reduced_relation(m, x_box, p.input_space, 1e-4);
  EXPECT_EQ(rel.delta, 0.0);
  EXPECT_EQ(rel.truncation_basis.cols(), 0);
  ASSERT_EQ(rel.generators.cols(), 1);  // only the input mismatch (B − PB_r) u_r
  EXPECT_LT((rel.generators.col(0).cwiseAbs() - Eigen::Vector3d(0, 0, 0.2)).norm(), 1e-15);
  EXPECT_GT(rel.epsilon, 0.0);
  // Worst case over random ±1 input sequences from e = 0: ‖C e‖ stays ≤ ε_r, and ε_r is not
  // wildly above what the closed loop reaches (the bound is informative).
  std::mt19937_64 rng(7);
  double reached = 0.0;
  const Eigen::MatrixXd M = m.A + m.B * rel.K;
  for (int run = 0; run < 200; ++run) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    for (int t = 0; t < 60; ++t) {
      const double u = (rng() & 1) ? 1.0 : -1.0;
      e = M * e + m.input_mismatch.col(0) * u;
      reached = std::max(reached, (m.C * e).norm());
      ASSERT_LE(e.dot(rel.set.D * e), rel.epsilon * rel.epsilon * (1 + 1e-9));
    }
  }
  EXPECT_LE(reached, rel.epsilon);
  EXPECT_GT(reached, 0.05 * rel.epsilon);
}

// A non-trivial reduction: P = e1 of a 3-D system with noise on every coordinate.
ReducedModel coupled_model(ReductionSpec& spec, Problem& p) {
  p = parse_problem(exact_problem(0.2, 0.15, "truncation = 0.02", "[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]"));
  p.model.A(2, 0) = 0.2;  // span(e1, e2) no longer invariant
  spec = *p.reduction;
  return model_of(p);
}

TEST(Reduction, InvarianceHoldsForRandomErrorsAndDisturbanceVertices) {
  ReductionSpec spec;
  Problem p;
  const ReducedModel m = coupled_model(spec, p);
  const Box x_box{Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4)};
  const ReducedRelation rel = quantify_reduced_relation(m, x_box, p.input_space, spec.truncation);
  ASSERT_GT(rel.delta, 0.0);
  ASSERT_LE(rel.delta, spec.truncation);
  EXPECT_TRUE(check_reduced_relation(m, rel).passed);
  // Independent of the solver and of check_reduced_relation: rebuild the disturbance terms
  // here from their definitions, sample e in R_r and random corners (and interior points).
  const Eigen::MatrixXd M = m.A + m.B * rel.K;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m.truncated_noise, Eigen::ComputeThinU);
  const Eigen::LLT<Eigen::MatrixXd> llt(rel.set.D);
  const Eigen::MatrixXd L_inv_t = Eigen::MatrixXd(llt.matrixU()).inverse();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> normal;
  double worst = 0.0;
  for (int s = 0; s < 20000; ++s) {
    Eigen::Vector3d direction(normal(rng), normal(rng), normal(rng));
    const double radius = s % 2 ? 1.0 : std::cbrt(std::abs(unit(rng)));
    const Eigen::Vector3d e = rel.epsilon * radius * (L_inv_t * direction.normalized());
    const bool corner = s % 3 != 0;
    auto pick = [&](double lo, double hi) {
      const double t = corner ? ((rng() & 1) ? 1.0 : -1.0) : unit(rng);
      return 0.5 * (lo + hi) + 0.5 * (hi - lo) * t;
    };
    const Eigen::Vector2d x_r(pick(x_box.lower(0), x_box.upper(0)), pick(x_box.lower(1), x_box.upper(1)));
    const Eigen::VectorXd u_r = Eigen::VectorXd::Constant(1, pick(p.input_space.lower(0), p.input_space.upper(0)));
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (Eigen::Index l = 0; l < svd.singularValues().size(); ++l)
      if (svd.singularValues()(l) > 0.0)
        g += svd.matrixU().col(l) * svd.singularValues()(l) * pick(-rel.truncation_radius, rel.truncation_radius);
    const Eigen::Vector3d d = (m.A * m.P + m.B * m.Q - m.P * m.A_r) * x_r + (m.B - m.P * m.B_r) * u_r +
                              (Eigen::Matrix3d::Identity() - m.P * m.P_pinv) * (m.a + m.A * m.c - m.c) + g;
    const Eigen::Vector3d next = M * e + d;
    worst = std::max(worst, std::sqrt(next.dot(rel.set.D * next)) / rel.epsilon);
  }
  EXPECT_LE(worst, 1.0 + 1e-9);
  EXPECT_GT(worst, 0.5);  // the samples reach the boundary region: the test can fail
}

TEST(Reduction, TruncationProbabilityMatchesMonteCarlo) {
  ReductionSpec spec;
  Problem p;
  const ReducedModel m = coupled_model(spec, p);
  const Box x_box{Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4)};
  const DisturbanceZonotope z = disturbance_zonotope(m, x_box, p.input_space, 1.0);
  ASSERT_EQ(z.truncated_rank, 1);
  for (const double budget : {0.02, 0.2}) {
    const double radius = truncation_radius_for(budget, z.truncated_rank);
    const double delta = truncation_probability(radius, z.truncated_rank);
    EXPECT_LE(delta, budget);
    EXPECT_GE(delta, budget * (1 - 1e-6));
    // Monte Carlo of (I − PP⁺)Bw w ∉ G with w ~ N(0, I_p).
    const Eigen::MatrixXd H_pinv = z.truncation_basis.completeOrthogonalDecomposition().pseudoInverse();
    std::mt19937_64 rng(3);
    std::normal_distribution<double> normal;
    const int N = 200000;
    int outside = 0;
    for (int k = 0; k < N; ++k) {
      Eigen::VectorXd w(m.Bw.cols());
      for (Eigen::Index i = 0; i < w.size(); ++i) w(i) = normal(rng);
      const Eigen::VectorXd s = H_pinv * (m.truncated_noise * w);
      if (s.cwiseAbs().maxCoeff() > radius) ++outside;
    }
    const double rate = static_cast<double>(outside) / N;
    const double sd = std::sqrt(delta * (1 - delta) / N);
    EXPECT_NEAR(rate, delta, 5 * sd) << "budget " << budget;
  }
  // Two independent directions: 1 − (1 − e)², not the union bound 2e.
  const double z2 = truncation_radius_for(0.1, 2);
  const double e = std::erfc(z2 / std::sqrt(2.0));
  EXPECT_NEAR(truncation_probability(z2, 2), 1 - (1 - e) * (1 - e), 1e-12);
}

TEST(Reduction, EndToEndVerifiedOnTheFullModelAndPolicyFileRoundTrip) {
  Problem p = parse_problem(exact_problem(0.05, 0.05, "truncation = 1e-3"));
  p.model.A(2, 0) = 0.05;
  const Synthesis s = synthesize(p);
  ASSERT_TRUE(s.reduction.has_value());
  const ReducedRelation& rel = s.reduction->relation;
  EXPECT_GT(rel.epsilon, 0.0);
  EXPECT_GT(rel.delta, 0.0);
  // Composition: the DP's δ is δ_ij + δ_r, the grid's own δ is kept.
  EXPECT_NEAR(s.delta(0, 0), std::min(1.0, s.reduction->grid_delta(0, 0) + rel.delta), 1e-15);
  // Û lies in U shrunk by the interface's worst case.
  EXPECT_GT(s.inputs.minCoeff(), -1.0);
  EXPECT_LT(s.inputs.maxCoeff(), 1.0);
  const std::string dir = test::make_temp_dir("reduction_roundtrip");
  const std::string path = dir + "/policy.h5";
  write_policy_file(path, make_policy_table(s));
  const PolicyTable t = read_policy_file(path);
  ASSERT_TRUE(t.reduction.has_value());
  EXPECT_EQ(t.reduction->relation.epsilon, rel.epsilon);
  EXPECT_EQ(t.reduction->relation.delta, rel.delta);
  EXPECT_LT((t.reduction->relation.K - rel.K).norm(), 1e-300 + 0.0);
  EXPECT_EQ(t.reduction->model.P, s.reduction->model.P);
  EXPECT_TRUE(check_reduced_relation(t.reduction->model, t.reduction->relation).passed);
  VerifyOptions o = default_verify_options(t);
  o.samples = 400;
  o.threads = 2;
  const VerifyResult r = verify_policy(t, o);
  EXPECT_TRUE(r.pass);
  EXPECT_TRUE(r.reduced);
  EXPECT_TRUE(r.reduction_sound);
  EXPECT_GT(r.exits.reduction_steps, 1000);
  EXPECT_EQ(r.exits.reduction_clamped, 0);
  // (Informative bounds on the full model are the soundness suite's job:
  // tests/soundness/test_reduction_soundness.cpp.)
  std::filesystem::remove_all(dir);
}

TEST(Reduction, TooSmallEpsilonMakesTheVerifierFail) {
  Problem p = parse_problem(exact_problem(0.05, 0.05, "truncation = 1e-3"));
  p.model.A(2, 0) = 0.05;
  PolicyTable t = make_policy_table(synthesize(p));
  ASSERT_TRUE(t.reduction.has_value());
  // A relation whose invariance is false: ε_r far too small for its D_r.
  t.reduction->relation.epsilon *= 0.02;
  // Keep the start inside: initial states exactly on the embedding (e0 = 0).
  VerifyOptions o = default_verify_options(t);
  o.samples = 400;
  o.threads = 2;
  const VerifyResult r = verify_policy(t, o);
  EXPECT_FALSE(r.reduction_sound);
  EXPECT_GT(r.exits.reduction_truncated_exits, 0);
  EXPECT_FALSE(r.pass);
}

TEST(Reduction, PolicyFileReductionGroupIsValidatedOnRead) {
  Problem p = parse_problem(exact_problem(0.05, 0.05, "truncation = 1e-3"));
  const std::string dir = test::make_temp_dir("reduction_bad_group");
  const std::string path = dir + "/policy.h5";
  PolicyTable t = make_policy_table(synthesize(p));
  t.reduction->relation.set.D(0, 0) = -1.0;
  write_policy_file(path, t);
  try {
    (void)read_policy_file(path);
    FAIL() << "a negative definite D_r was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/reduction/D"), std::string::npos) << e.what();
  }
  t = make_policy_table(synthesize(p));
  t.reduction->grid_delta = Eigen::MatrixXd::Constant(2, 2, 0.1);  // wrong shape for one layer
  write_policy_file(path, t);
  try {
    (void)read_policy_file(path);
    FAIL() << "a wrongly shaped grid_delta was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/reduction/grid_delta"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

void expect_error(const std::string& text, const std::string& key, const std::string& what) {
  try {
    const Problem p = parse_problem(text);
    (void)synthesize(p);
    FAIL() << "accepted; expected an error naming " << key;
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(key), std::string::npos) << message;
    EXPECT_NE(message.find(what), std::string::npos) << message;
  }
}

TEST(Reduction, BadInputIsRefusedNamingTheKey) {
  // P without full column rank.
  expect_error(exact_problem(0, 0, "", "[[1.0, 2.0], [1.0, 2.0], [0.0, 0.0]]"), "reduction.projection", "full column rank");
  // Mismatched sizes.
  expect_error(exact_problem(0, 0, "", "[[1.0, 0.0], [0.0, 1.0]]"), "reduction.projection", "expected n×r");
  expect_error(exact_problem(0, 0, "offset = [1.0, 2.0]"), "reduction.offset", "expected 3");
  expect_error(exact_problem(0, 0, "", "[[1.0], [0.0], [0.0]]"), "state_space", "reduced dimension");
  expect_error(exact_problem(0, 0, "colour = 3"), "reduction.colour", "unknown key");
  expect_error(exact_problem(0, 0, "dimension = 2"), "reduction.dimension", "together with");
  expect_error(exact_problem(0, 0, "truncation = 0.7"), "reduction.truncation", "(0, 0.5)");
  // The reduced noise covariance singular on the grid's axes (x3 has no noise).
  expect_error(exact_problem(0, 0, "", "[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]"), "reduction.projection", "singular");
  // An infeasible reduction LMI: the dropped coordinate is unstable and uncontrollable.
  {
    std::string text = exact_problem(0.0, 0.3);
    text.replace(text.find("[0.0, 0.0, 0.5]"), 15, "[0.0, 0.0, 1.5]");
    expect_error(text, "[reduction]", "infeasible");
  }
  // A reduction whose interface leaves no room inside U.
  {
    std::string text = exact_problem(0.2, 0.3);
    text.replace(text.find("[0.0, 0.0, 0.5]"), 15, "[0.0, 0.0, 0.9]");
    text.replace(text.find("lower = [-1.0]"), 14, "lower = [-0.01]");
    text.replace(text.find("upper = [1.0]"), 13, "upper = [0.01]");
    try {
      (void)synthesize(parse_problem(text));
    } catch (const Error& e) {
      const std::string message = e.what();
      // Either the LMI or the input box refuses it; both name what would work.
      EXPECT_TRUE(message.find("inputs") != std::string::npos || message.find("[reduction]") != std::string::npos)
          << message;
    }
  }
}

// [layers_auto] with a [reduction] (docs/reduction.md, docs/tuning.md): one quantification of
// R_r covers every candidate (ε_1 ≤ reduction.cover_epsilon, with the search's D), the
// candidates' ε-labels use ε_r + ε_i, the written problem states cover_epsilon and
// reproduces the bound, and the tuned policy passes the verifier on the full model.
TEST(Reduction, LayersAutoWithAReductionCoversEveryCandidate) {
  std::string text = exact_problem(0.01, 0.01, "truncation = 1e-3\ncover_epsilon = 0.45");
  const std::string layers = "[[layers]]\nepsilon = 0.3\n";
  ASSERT_NE(text.find(layers), std::string::npos);
  text.replace(text.find(layers), layers.size(), "[layers_auto]\ncount = 2\nobjective = \"mean\"\nbudget_seconds = 30\n");
  Problem p = parse_problem(text);
  p.model.A(2, 0) = 0.01;
  const LayerSearchResult r = search_layers(p);
  ASSERT_TRUE(r.synthesis.reduction.has_value());
  const double epsilon_r = r.synthesis.reduction->relation.epsilon;
  EXPECT_GT(epsilon_r, 0.0);
  EXPECT_EQ(r.synthesis.reduction->cover_epsilon, 0.45);
  // Every candidate lies below the cover and fits the composed precision in the goal (side 2).
  EXPECT_LE(r.epsilon_high, 0.45);
  EXPECT_LE(r.epsilon_high + epsilon_r, 1.0 + 1e-12);
  for (const auto& c : r.configurations)
    if (!c.epsilon.empty()) {
      EXPECT_LE(c.epsilon.front(), 0.45 * (1 + 1e-9));
    }
  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  EXPECT_GT(w.objective, 0.0);
  ASSERT_TRUE(r.problem.reduction && r.problem.reduction->cover_epsilon);
  EXPECT_EQ(*r.problem.reduction->cover_epsilon, 0.45);
  EXPECT_NE(r.problem.source_text.find("cover_epsilon = 0.45"), std::string::npos) << r.problem.source_text;
  // The written problem reproduces the same reduction and bound without the search.
  Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  written.model.A(2, 0) = 0.01;
  const Synthesis s = synthesize(written);
  ASSERT_TRUE(s.reduction.has_value());
  EXPECT_EQ(s.reduction->relation.epsilon, epsilon_r);
  const PolicyTable t = make_policy_table(s);
  EXPECT_EQ(initial_decision(t, *p.initial_state).lower_bound, w.bound_at_initial_state);
  // The composed labels: a layer-1 ε above the cover is refused naming the key.
  {
    Problem above = written;
    above.layers.front().epsilon = 0.7;
    above.layers.resize(1);
    try {
      (void)synthesize(above);
      ADD_FAILURE() << "a layer above reduction.cover_epsilon was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("reduction.cover_epsilon"), std::string::npos) << e.what();
    }
  }
  // Sound on the full model.
  VerifyOptions o = default_verify_options(t);
  o.samples = 300;
  o.threads = 2;
  const VerifyResult v = verify_policy(t, o);
  EXPECT_TRUE(v.pass);
  EXPECT_TRUE(v.reduction_sound);
}

// Plots of a reduced policy draw the regions' pre-images in x_r: shifted by −Cc.
TEST(Reduction, PlottedRegionsAreShiftedByTheOutputOffset) {
  Problem p = parse_problem(exact_problem(0.0, 0.0, "offset = [0.5, 0.0, 0.0]"));
  const Synthesis s = synthesize(p);
  ASSERT_TRUE(s.reduction.has_value());
  ASSERT_NEAR(s.reduction->model.output_offset(0), 0.5, 1e-15);
  const PolicyTable t = make_policy_table(s);
  bool found = false;
  for (const auto& shape : plots::region_shapes(t)) {
    if (shape.name != "goal") continue;
    found = true;
    ASSERT_EQ(shape.corners.size(), 4u);
    double lo = 1e9, hi = -1e9;
    for (const auto& c : shape.corners) lo = std::min(lo, c(0)), hi = std::max(hi, c(0));
    EXPECT_NEAR(lo, 0.5, 1e-12);  // goal x1 ∈ [1, 3] ⇔ x_r1 ∈ [0.5, 2.5]
    EXPECT_NEAR(hi, 2.5, 1e-12);
  }
  EXPECT_TRUE(found);
}

TEST(Reduction, SingularFullNoiseIsAcceptedWithAReduction) {
  const Problem p = parse_problem(exact_problem());  // x3 has no noise: Bw Bwᵀ singular
  EXPECT_THROW(make_linear_model(p.model), Error);
  EXPECT_NO_THROW((void)synthesize(p));
}

TEST(Reduction, AutomaticProjectionByBalancedTruncation) {
  // dimension = 2 on the exact system: the balanced span must contain the observable,
  // reachable part span(e1, e2); the grid then lives in its coordinates.
  std::string text = exact_problem(0.0, 0.2, "", "[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]");
  text.replace(text.find("projection = [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]"), 49, "dimension = 2");
  const Problem p = parse_problem(text);
  const ReducedModel m = model_of(p);
  EXPECT_EQ(m.method, "balanced truncation");
  ASSERT_EQ(m.P.cols(), 2);
  EXPECT_LT((m.P.transpose() * m.P - Eigen::Matrix2d::Identity()).norm(), 1e-12);
  // The span is nearly (e1, e2): the third coordinate carries little of it.
  EXPECT_LT(m.P.row(2).norm(), 0.5);
}

}  // namespace
}  // namespace mlsr
