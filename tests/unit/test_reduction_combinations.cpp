// Every combination of the grid layers' relation and interface with [reduction] (issue 24,
// SPEC §12, §15; docs/reduction.md "Composition"): a box grid layer with an ellipsoid or a box
// R_r, and a grid interface u_r = û + K (x_r − x̂) with R_r. Checked against independent
// computations: the composed output set (the Minkowski sum of C_r(ε S) and C(ε_r S_r), and
// random error pairs whose outputs land in it), R_r's cover of x_r (the grid box enlarged by the
// box layer's half-widths), the input budget (Û inside U_r shrunk by the margin, U_r inside U
// shrunk by |Q x_r + K_r e|, the policy file's actuator box), and bad input naming the key.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/reduction/reduction.hpp"
#include "common/spec/problem.hpp"
#include "support/coupled3d_problem.hpp"
#include "support/test_support.hpp"
#include "synth/reduction_composition.hpp"
#include "synth/synthesis.hpp"

namespace mlsr {
namespace {

using test::combination_problem;

const char* shape_line(RelationShape s) { return s == RelationShape::box ? "shape = \"box\"" : ""; }

// A box grid layer with R_r of `reduction_shape`: the composed output box is, per output k,
// ε Σ_l |C_r,kl| w_l + (ε_r Σ_l |C_kl| w_r,l for a box R_r, ε_r for an ellipsoid), rounded up only.
void expect_composed_box(RelationShape reduction_shape) {
  const Problem p = parse_problem(combination_problem(shape_line(reduction_shape), 0.6, "[similarity]\nshape = \"box\"\n"));
  const Synthesis s = synthesize(p);
  ASSERT_TRUE(s.reduction.has_value());
  ASSERT_EQ(s.similarity.shape, RelationShape::box);
  ASSERT_TRUE(s.model.frame.isIdentity(0.0));  // Bw_r Bw_rᵀ is diagonal: the grid frame is x_r's
  const ReducedRelation& rel = s.reduction->relation;
  ASSERT_EQ(rel.shape, reduction_shape);
  const double eps = p.layers.front().epsilon;
  const Eigen::VectorXd& w = s.similarity.box;
  const Eigen::MatrixXd& C_r = s.model.C;           // the grid's outputs (C P)
  const Eigen::MatrixXd& C = s.reduction->model.C;  // the full model's
  const Eigen::Index q = C.rows();

  // Independent composed radii, from the definitions.
  Eigen::VectorXd expected(q);
  for (Eigen::Index k = 0; k < q; ++k) {
    double grid = 0.0, reduced = 0.0;
    for (Eigen::Index l = 0; l < C_r.cols(); ++l) grid += std::abs(C_r(k, l)) * eps * w(l);
    if (reduction_shape == RelationShape::box) {
      for (Eigen::Index l = 0; l < C.cols(); ++l) reduced += std::abs(C(k, l)) * rel.epsilon * rel.box(l);
    } else {
      reduced = rel.epsilon;  // C(ε_r S_r) lies in the 2-norm ball of ε_r, so within ε_r per output
    }
    expected(k) = grid + reduced;
  }
  const ReductionQuantification qc = quantify_and_compose(p, reduced_setup(p), s.model, s.similarity, {eps});
  ASSERT_EQ(qc.composed_outputs.size(), 1u);
  const OutputSet& o = qc.composed_outputs[0];
  ASSERT_TRUE(o.is_box);
  for (Eigen::Index k = 0; k < q; ++k) {
    EXPECT_GE(o.radii(k), expected(k)) << "output " << k;  // sound: never below
    EXPECT_NEAR(o.radii(k), expected(k), 1e-12 * (1 + expected(k))) << "output " << k;
  }
  EXPECT_EQ(qc.relation.epsilon, rel.epsilon);
  EXPECT_EQ(s.delta, composed_delta(s.reduction->grid_delta, &rel));

  // R_r covers x_r over the grid box enlarged by the box layer's half-widths ε w (not an ellipsoid's).
  for (Eigen::Index k = 0; k < w.size(); ++k) {
    EXPECT_NEAR(rel.reduced_lower(k), s.grid_problem.state_space.lower(k) - eps * w(k), 1e-12);
    EXPECT_NEAR(rel.reduced_upper(k), s.grid_problem.state_space.upper(k) + eps * w(k), 1e-12);
  }

  // Random (vertex-heavy) error pairs e ∈ ε S, e_r ∈ ε_r S_r: C_r e + C e_r lies in the composed box,
  // and the vertices reach its faces (the test can fail).
  std::mt19937_64 rng(2412);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const ErrorSet reduced_set = rel.error_set();
  double reached = 0.0;
  for (int sample = 0; sample < 20000; ++sample) {
    const bool vertex = sample % 2 == 0;
    Eigen::VectorXd e(w.size()), e_r(C.cols());
    for (Eigen::Index l = 0; l < e.size(); ++l) e(l) = eps * w(l) * (vertex ? (rng() & 1 ? 1.0 : -1.0) : unit(rng));
    if (reduction_shape == RelationShape::box) {
      for (Eigen::Index l = 0; l < e_r.size(); ++l)
        e_r(l) = rel.epsilon * rel.box(l) * (vertex ? (rng() & 1 ? 1.0 : -1.0) : unit(rng));
    } else {
      for (Eigen::Index l = 0; l < e_r.size(); ++l) e_r(l) = unit(rng);
      e_r *= rel.epsilon / std::sqrt(gauge_squared(reduced_set, e_r));  // on the ellipsoid's boundary
    }
    const Eigen::VectorXd y = C_r * e + C * e_r;
    for (Eigen::Index k = 0; k < q; ++k) {
      EXPECT_LE(std::abs(y(k)), o.radii(k) * (1 + 1e-12)) << "sample " << sample;
      reached = std::max(reached, std::abs(y(k)) / o.radii(k));
    }
  }
  EXPECT_GT(reached, reduction_shape == RelationShape::box ? 0.999 : 0.8);
}

TEST(ReductionCombinations, BoxGridLayerWithBoxReductionComposesTheMinkowskiSum) {
  expect_composed_box(RelationShape::box);
}

TEST(ReductionCombinations, BoxGridLayerWithEllipsoidReductionComposesTheMinkowskiSum) {
  expect_composed_box(RelationShape::ellipsoid);
}

// The grid interface with R_r: Û lies in U_r shrunk by the margin, U_r in U shrunk by the
// reduction's interface; the policy file stores U_r as the grid controller's actuator box (its
// read-back checks Û and every K_ij's excursion against the margin) and U as /reduction's.
TEST(ReductionCombinations, GridInterfaceLeavesItsMarginInsideTheReductionsInputBox) {
  for (const char* grid_shape : {"ellipsoid", "box"}) {
    const std::string text = combination_problem("shape = \"box\"", 0.5,
                                                 std::string("[similarity]\nshape = \"") + grid_shape +
                                                     "\"\n[interface]\nfeedback = \"optimised\"\nmargin = [0.2]\n");
    const Problem p = parse_problem(text);
    EXPECT_EQ(p.input_space.lower(0), -2.0);  // U stays whole in the problem: R_r is quantified over it
    const Synthesis s = synthesize(p);
    ASSERT_TRUE(s.reduction.has_value());
    ASSERT_FALSE(s.similarity.K.empty()) << grid_shape;
    const ReductionQuantification qc = quantify_and_compose(p, reduced_setup(p), s.model, s.similarity, {0.5});
    const Box& U_r = qc.interface_inputs;
    EXPECT_GT(U_r.lower(0), -2.0);  // the reduction's interface takes its share of U
    EXPECT_LT(U_r.upper(0), 2.0);
    EXPECT_NEAR(qc.grid_inputs.lower(0), U_r.lower(0) + 0.2, 1e-15);
    EXPECT_NEAR(qc.grid_inputs.upper(0), U_r.upper(0) - 0.2, 1e-15);
    EXPECT_EQ(s.grid_problem.input_space.lower, qc.grid_inputs.lower);
    EXPECT_EQ(s.grid_problem.input_space.upper, qc.grid_inputs.upper);
    EXPECT_GE(s.inputs.minCoeff(), U_r.lower(0) + 0.2 - 1e-12);
    EXPECT_LE(s.inputs.maxCoeff(), U_r.upper(0) - 0.2 + 1e-12);
    // The gain's excursion on layer 1's relation stays within the margin.
    const ErrorSet grid_set = layer_error_set(s.similarity);
    EXPECT_LE(input_excursion(grid_set, 0.5, s.similarity.K[0][0].row(0)), 0.2 * (1 + 1e-9)) << grid_shape;

    const std::string dir = test::make_temp_dir(std::string("reduction_interface_") + grid_shape);
    write_policy_file(dir + "/policy.h5", make_policy_table(s));
    const PolicyTable t = read_policy_file(dir + "/policy.h5");
    ASSERT_EQ(t.K.size(), 1u);
    EXPECT_EQ(t.input_lower, U_r.lower);
    EXPECT_EQ(t.input_upper, U_r.upper);
    ASSERT_TRUE(t.reduction.has_value());
    EXPECT_EQ(t.reduction->input_lower(0), -2.0);
    EXPECT_EQ(t.reduction->input_upper(0), 2.0);
    std::filesystem::remove_all(dir);
  }
}

// A margin that fits U (±2) but not U_r (±1.85: U shrunk by the reduction's interface) is an
// error naming interface.margin and what would work; so in `mlsr quantify` (quantify_and_compose).
TEST(ReductionCombinations, MarginThatLeavesNoReducedInputsIsRefusedNamingTheKey) {
  const Problem p = parse_problem(
      combination_problem("shape = \"box\"", 0.5, "[interface]\nfeedback = \"optimised\"\nmargin = [1.9]\n"));
  auto expect_refused = [](const auto& call, const char* where) {
    try {
      call();
      ADD_FAILURE() << where << ": a margin wider than U_r was accepted";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("interface.margin"), std::string::npos) << m;
      EXPECT_NE(m.find("what would work"), std::string::npos) << m;
    }
  };
  expect_refused([&] { (void)synthesize(p); }, "synthesize");
  const GridSetup g = grid_setup(p);
  const LayerSimilarity layers = quantify_layers(similarity_input(g.grid_problem, g.model, g.grid));
  expect_refused([&] { (void)quantify_and_compose(p, *g.reduced, g.model, layers, {0.5}); }, "quantify");
}

}  // namespace
}  // namespace mlsr
