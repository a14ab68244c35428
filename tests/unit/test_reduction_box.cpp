// The reduced-order relation R_r with a box error set (SPEC §12 with §15, docs/reduction.md):
// invariance checked independently of the solver and of check_reduced_box (the disturbance
// rebuilt from its definition, random and vertex points of the box mapped by the error
// dynamics), the check's power (a too-small box, a wrong K), the interface's excursion inside
// U, the policy file's /reduction/shape and /reduction/box, the composition with the grid
// layers (one library function), end-to-end verification on the full model with its exit and
// clamp counts, the verifier's power, and bad input naming the key.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/reduction/reduction.hpp"
#include "support/coupled3d_problem.hpp"
#include "support/test_support.hpp"
#include "synth/relation/reduced_relation.hpp"
#include "synth/relation/reduced_relation_box.hpp"
#include "synth/pipeline/reduction_composition.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

using test::coupled_problem;

ReducedModel model_of(const Problem& p) { return make_reduced_model(p.model, *p.reduction, p.input_space, p.source_path); }

ReducedRelation box_relation(const Problem& p, const ReducedModel& m) {
  ReducedRelationOptions o;
  o.shape = RelationShape::box;
  o.interface_share = p.reduction->interface_share;
  return quantify_reduced_relation(m, Box{Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4)}, p.input_space,
                                   p.reduction->truncation, o);
}

// max over samples of max_k |(M e + d)_k| / (ε_r w_k), with d rebuilt from SPEC §12's formula.
double worst_image_ratio(const Problem& p, const ReducedModel& m, const ReducedRelation& rel, int samples) {
  const Eigen::MatrixXd M = m.A + m.B * rel.K;
  const Eigen::VectorXd W = rel.epsilon * rel.set.box;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m.truncated_noise, Eigen::ComputeThinU);
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  double worst = 0.0;
  for (int s = 0; s < samples; ++s) {
    const bool corner = s % 3 != 0;
    auto pick = [&](double lo, double hi) {
      const double t = corner ? ((rng() & 1) ? 1.0 : -1.0) : unit(rng);
      return 0.5 * (lo + hi) + 0.5 * (hi - lo) * t;
    };
    Eigen::VectorXd e(3);
    for (int k = 0; k < 3; ++k) e(k) = pick(-W(k), W(k));
    const Eigen::Vector2d x_r(pick(-4, 4), pick(-4, 4));
    const Eigen::VectorXd u_r = Eigen::VectorXd::Constant(1, pick(p.input_space.lower(0), p.input_space.upper(0)));
    Eigen::VectorXd g = Eigen::VectorXd::Zero(3);
    for (Eigen::Index l = 0; l < svd.singularValues().size(); ++l)
      if (svd.singularValues()(l) > 0.0)
        g += svd.matrixU().col(l) * svd.singularValues()(l) * pick(-rel.truncation_radius, rel.truncation_radius);
    const Eigen::VectorXd d = (m.A * m.P + m.B * m.Q - m.P * m.A_r) * x_r + (m.B - m.P * m.B_r) * u_r +
                              (Eigen::MatrixXd::Identity(3, 3) - m.P * m.P_pinv) * (m.a + m.A * m.c - m.c) + g;
    const Eigen::VectorXd next = M * e + d;
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(next(k)) / W(k));
  }
  return worst;
}

TEST(ReductionBox, InvarianceHoldsForRandomAndVertexErrorsIndependentOfTheSolver) {
  const Problem p = parse_problem(coupled_problem());
  const ReducedModel m = model_of(p);
  const ReducedRelation rel = box_relation(p, m);
  ASSERT_EQ(rel.set.shape, RelationShape::box);
  ASSERT_EQ(rel.set.box.size(), 3);
  EXPECT_GT(rel.epsilon, 0.0);
  EXPECT_GT(rel.delta, 0.0);
  EXPECT_LE(rel.delta, 0.02);
  EXPECT_TRUE(check_reduced_relation(m, rel).passed);
  // The box's output condition: ‖C e‖_∞ ≤ ε_r on R_r.
  EXPECT_LE((m.C.cwiseAbs() * rel.set.box).maxCoeff(), 1.0 + 1e-12);
  const double worst = worst_image_ratio(p, m, rel, 30000);
  EXPECT_LE(worst, 1.0 + 1e-9);
  EXPECT_GT(worst, 0.6);  // the samples reach the box's faces: the test can fail
  // The interface's excursion on the box's vertices stays within its share of U.
  const double share = p.reduction->interface_share * 0.5 * (p.input_space.upper(0) - p.input_space.lower(0));
  double excursion = 0.0;
  for (int v = 0; v < 8; ++v) {
    Eigen::VectorXd e(3);
    for (int k = 0; k < 3; ++k) e(k) = ((v >> k) & 1 ? -1.0 : 1.0) * rel.epsilon * rel.set.box(k);
    excursion = std::max(excursion, std::abs((rel.K * e)(0)));
  }
  EXPECT_LE(excursion, share * (1 + 1e-9));
  EXPECT_NEAR(excursion, input_excursion(rel.set, rel.epsilon, rel.K.row(0)), 1e-12);
}

TEST(ReductionBox, TheCheckHasPower) {
  const Problem p = parse_problem(coupled_problem());
  const ReducedModel m = model_of(p);
  const ReducedRelation rel = box_relation(p, m);
  ReducedRelation small = rel;
  small.epsilon *= 0.9;  // the smallest invariant box with this K, shrunk: not invariant
  const ReducedRelationCheck c = check_reduced_relation(m, small);
  EXPECT_FALSE(c.passed);
  EXPECT_GT(worst_image_ratio(p, m, small, 30000), 1.0);  // and the independent sampling agrees
  ReducedRelation wrong_gain = rel;
  wrong_gain.K = rel.K.array() + 3.0;
  EXPECT_FALSE(check_reduced_relation(m, wrong_gain).passed);
}

TEST(ReductionBox, BoxOutputSetLiesWithinItsEpsilon) {
  // The box's output set C(ε_r S) has radii ≤ ε_r (its output condition); the ellipsoid of the
  // same reduction is printed beside it (on this toy the ellipsoid is smaller: neither shape wins always).
  const Problem p = parse_problem(coupled_problem("truncation = 0.02"));
  const ReducedModel m = model_of(p);
  const ReducedRelation ellipsoid = quantify_reduced_relation(m, Box{Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4)},
                                                              p.input_space, 0.02);
  const ReducedRelation box = box_relation(parse_problem(coupled_problem()), m);
  EXPECT_EQ(ellipsoid.set.shape, RelationShape::ellipsoid);
  const OutputSet o = output_set(box.set, m.C, box.epsilon);
  std::printf("ε_r: ellipsoid %.4f, box %.4f (output radii %.4f, %.4f)\n", ellipsoid.epsilon, box.epsilon, o.radii(0),
              o.radii(1));
  EXPECT_LE(o.radii.maxCoeff(), box.epsilon * (1 + 1e-12));
}

TEST(ReductionBox, SynthesisComposesVerifiesAndRoundTripsThePolicyFile) {
  const Problem p = parse_problem(coupled_problem());
  const Synthesis s = synthesize(p);
  ASSERT_TRUE(s.reduction.has_value());
  const ReducedRelation& rel = s.reduction->relation;
  ASSERT_EQ(rel.set.shape, RelationShape::box);
  // Composition (the library's one rule): δ_ij + δ_r, and the quantify report's numbers agree.
  EXPECT_EQ(s.delta, composed_delta(s.reduction->grid_delta, &rel));
  const ReducedSetup setup = reduced_setup(p);
  const ReductionQuantification q =
      quantify_and_compose(p, setup, s.model, s.similarity, std::vector<double>{0.3});
  EXPECT_EQ(q.relation.epsilon, rel.epsilon);
  EXPECT_EQ(q.composed_delta, s.delta);
  ASSERT_EQ(q.composed_outputs.size(), 1u);
  ASSERT_TRUE(q.composed_outputs[0].is_box);
  const OutputSet r_out = output_set(rel.set, setup.model.C, rel.epsilon);
  EXPECT_NEAR(q.composed_outputs[0].radii(0), 0.3 + r_out.radii(0), 1e-12);

  const std::string dir = test::make_temp_dir("reduction_box_roundtrip");
  const std::string path = dir + "/policy.h5";
  write_policy_file(path, make_policy_table(s));
  const PolicyTable t = read_policy_file(path);
  ASSERT_TRUE(t.reduction.has_value());
  EXPECT_EQ(t.reduction->relation.set.shape, RelationShape::box);
  EXPECT_EQ(t.reduction->relation.set.box, rel.set.box);
  EXPECT_EQ(t.reduction->relation.epsilon, rel.epsilon);
  EXPECT_EQ(t.reduction->relation.set.D.size(), 0);
  EXPECT_TRUE(check_reduced_relation(t.reduction->model, t.reduction->relation).passed);
  VerifyOptions o = default_verify_options(t);
  o.samples = 400;
  o.threads = 2;
  const VerifyResult r = verify_policy(t, o);
  EXPECT_TRUE(r.pass);
  EXPECT_TRUE(r.reduction_sound);
  EXPECT_GT(r.exits.reduction_steps, 1000);
  EXPECT_EQ(r.exits.reduction_truncated_exits, 0);
  EXPECT_EQ(r.exits.reduction_clamped, 0);
  EXPECT_EQ(r.exits.input_violations, 0);
  EXPECT_GT(r.exits.reduction_max_ratio, 0.05);  // the relation is exercised

  // Power: the same policy with the box shrunk far below invariance is flagged.
  PolicyTable broken = t;
  broken.reduction->relation.epsilon *= 0.02;
  const VerifyResult b = verify_policy(broken, o);
  EXPECT_FALSE(b.reduction_sound);
  EXPECT_GT(b.exits.reduction_truncated_exits, 0);
  EXPECT_FALSE(b.pass);
  std::filesystem::remove_all(dir);
}

TEST(ReductionBox, BadInputIsRefusedNamingTheKey) {
  try {
    (void)parse_problem(coupled_problem("shape = \"sphere\""));
    FAIL() << "an unknown reduction.shape was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("reduction.shape"), std::string::npos) << m;
    EXPECT_NE(m.find("\"box\""), std::string::npos) << m;
  }
  // A box for the grid layers of a reduced model is accepted (issue 24: every combination).
  EXPECT_EQ(parse_problem(coupled_problem("shape = \"box\"", "[similarity]\nshape = \"box\"\n")).similarity_shape,
            RelationShape::box);
  // An unstable uncontrollable dropped coordinate: no invariant box, an error naming [reduction].
  std::string unstable = coupled_problem();
  unstable.replace(unstable.find("[0.2, 0.0, 0.5]"), 15, "[0.2, 0.0, 1.5]");
  unstable.replace(unstable.find("[[0.5], [0.3], [0.2]]"), 21, "[[0.5], [0.3], [0.0]]");
  try {
    (void)synthesize(parse_problem(unstable));
    FAIL() << "an unstable dropped coordinate was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("[reduction] shape = \"box\""), std::string::npos) << m;
    EXPECT_NE(m.find("what would work"), std::string::npos) << m;
  }
}

// The experiment files of this work parse with the relation and interface their headers state.
TEST(ReductionBox, ExperimentFilesParseWithTheirRelations) {
  for (const char* file : {"experiments/benchmarks/bas4d_reduced_box.toml", "experiments/benchmarks/bas4d_reduced_box_band.toml",
                           "experiments/benchmarks/bas4d_reduced_box_grid.toml"}) {
    const Problem p = load_problem(test::source_path(file));
    ASSERT_TRUE(p.reduction.has_value()) << file;
    EXPECT_EQ(p.reduction->shape, RelationShape::box) << file;
  }
  EXPECT_EQ(load_problem(test::source_path("experiments/benchmarks/bas4d_reduced.toml")).reduction->shape,
            RelationShape::ellipsoid);
  EXPECT_EQ(load_problem(test::source_path("experiments/benchmarks/bas4d_reduced_box_grid.toml")).similarity_shape,
            RelationShape::box);  // a box grid layer with [reduction] (issue 24, every combination)
  struct Expected {
    const char* file;
    RelationShape shape;
  };
  for (const Expected& e : {Expected{"experiments/benchmarks/integrator_chain_3_optimised.toml", RelationShape::ellipsoid},
                            Expected{"experiments/benchmarks/syscore_package_delivery_feedback.toml", RelationShape::box},
                            Expected{"experiments/benchmarks/syscore_carpark2d_feedback.toml", RelationShape::box}}) {
    const Problem p = load_problem(test::source_path(e.file));
    EXPECT_EQ(p.similarity_shape, e.shape) << e.file;
    EXPECT_EQ(p.interface.feedback, FeedbackMode::optimised) << e.file;
    EXPECT_EQ(p.input_space.upper(0), p.interface.actuator.upper(0) - p.interface.margin(0)) << e.file;
  }
}

}  // namespace
}  // namespace mlsr
