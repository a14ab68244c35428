// Every combination of the grid layers' relation and interface with [reduction] (issue 24,
// SPEC §12, §15; docs/reduction.md "Composition"): a box grid layer with an ellipsoid or a box
// R_r, and a grid interface u_r = û + K (x_r − x̂) with R_r. Checked against independent
// computations: the composed output set (the Minkowski sum of C_r(ε S) and C(ε_r S_r), and
// random error pairs whose outputs land in it), R_r's cover of x_r (the grid box enlarged by the
// box layer's half-widths), the input budget (Û inside U_r shrunk by the margin, U_r inside U
// shrunk by |Q x_r + K_r e|, the policy file's actuator box), and bad input naming the key.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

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
#include "synth/search/layer_search.hpp"
#include "synth/pipeline/reduction_composition.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

using test::combination_problem;
using test::coupled_problem;

const char* shape_line(RelationShape s) { return s == RelationShape::box ? "shape = \"box\"" : ""; }

// A box grid layer with R_r of `reduction_shape`: the composed output box is, per output k,
// ε Σ_l |C_r,kl| w_l + (ε_r Σ_l |C_kl| w_r,l for a box R_r, ε_r for an ellipsoid), rounded up only.
void expect_composed_box(RelationShape reduction_shape) {
  const Problem p = parse_problem(combination_problem(shape_line(reduction_shape), 0.6, "[similarity]\nshape = \"box\"\n"));
  const Synthesis s = synthesize(p);
  ASSERT_TRUE(s.reduction.has_value());
  ASSERT_EQ(s.similarity.set.shape, RelationShape::box);
  ASSERT_TRUE(s.model.frame.isIdentity(0.0));  // Bw_r Bw_rᵀ is diagonal: the grid frame is x_r's
  const ReducedRelation& rel = s.reduction->relation;
  ASSERT_EQ(rel.set.shape, reduction_shape);
  const double eps = p.layers.front().epsilon;
  const Eigen::VectorXd& w = s.similarity.set.box;
  const Eigen::MatrixXd& C_r = s.model.C;           // the grid's outputs (C P)
  const Eigen::MatrixXd& C = s.reduction->model.C;  // the full model's
  const Eigen::Index q = C.rows();

  // Independent composed radii, from the definitions.
  Eigen::VectorXd expected(q);
  for (Eigen::Index k = 0; k < q; ++k) {
    double grid = 0.0, reduced = 0.0;
    for (Eigen::Index l = 0; l < C_r.cols(); ++l) grid += std::abs(C_r(k, l)) * eps * w(l);
    if (reduction_shape == RelationShape::box) {
      for (Eigen::Index l = 0; l < C.cols(); ++l) reduced += std::abs(C(k, l)) * rel.epsilon * rel.set.box(l);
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
  const ErrorSet reduced_set = rel.set;
  double reached = 0.0;
  for (int sample = 0; sample < 20000; ++sample) {
    const bool vertex = sample % 2 == 0;
    Eigen::VectorXd e(w.size()), e_r(C.cols());
    for (Eigen::Index l = 0; l < e.size(); ++l) e(l) = eps * w(l) * (vertex ? (rng() & 1 ? 1.0 : -1.0) : unit(rng));
    if (reduction_shape == RelationShape::box) {
      for (Eigen::Index l = 0; l < e_r.size(); ++l)
        e_r(l) = rel.epsilon * rel.set.box(l) * (vertex ? (rng() & 1 ? 1.0 : -1.0) : unit(rng));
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
    const ErrorSet grid_set = s.similarity.set;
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

// A given [similarity] box with [reduction] weighs x_r: its output condition is checked on C_r
// (the reader does not know P yet), not on the full C, which has n = 3 columns; the reader used
// to compare the two and stop with an internal error. A box that misses the condition on C_r
// exits 1 naming the key and the factor.
TEST(ReductionCombinations, GivenBoxWithAReductionIsCheckedOnTheReducedOutput) {
  const std::string dir = test::make_temp_dir("reduction_given_box");
  const auto run = [&](const std::string& box) {
    const std::string path = dir + "/given.toml";
    test::write_file(path, combination_problem("shape = \"box\"", 0.5, "[similarity]\nshape = \"box\"\nbox = " + box + "\n"));
    return test::run_mlsr("synth " + path + " -o " + dir + "/p.h5 --json");
  };
  const auto good = run("[1.0, 0.5]");
  ASSERT_EQ(good.exit_code, 0) << good.err;
  EXPECT_GT(nlohmann::json::parse(good.out)["bound_at_initial_state"].get<double>(), 0.0);
  const auto bad = run("[1.5, 1.0]");
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
  EXPECT_NE(bad.err.find("similarity.box"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("divided by 1.5"), std::string::npos) << bad.err;
  EXPECT_EQ(bad.err.find("internal"), std::string::npos) << bad.err;
}

// `mlsr quantify --json` on a combination (grid box with an optimised gain, box R_r) reports the
// composed numbers of the library, U_r and Û's box; `mlsr synth` the library's bound.
TEST(ReductionCombinations, CommandLineReportsTheComposedNumbers) {
  const std::string text = combination_problem("shape = \"box\"", 0.5,
                                               "[similarity]\nshape = \"box\"\n[interface]\nfeedback = \"optimised\"\nmargin = [0.2]\n");
  const std::string dir = test::make_temp_dir("reduction_combination_cli");
  const std::string path = dir + "/combo.toml";
  test::write_file(path, text);
  const auto out = test::run_mlsr("quantify " + path + " --json");
  ASSERT_EQ(out.exit_code, 0) << out.err;
  const auto j = nlohmann::json::parse(out.out);
  const Problem p = parse_problem(text);
  const Synthesis s = synthesize(p);
  const ReductionQuantification q = quantify_and_compose(p, reduced_setup(p), s.model, s.similarity, {0.5});
  EXPECT_EQ(j["shape"], "box");
  EXPECT_EQ(j["reduction"]["shape"], "box");
  EXPECT_EQ(j["reduction"]["epsilon"].get<double>(), q.relation.epsilon);
  ASSERT_EQ(j["reduction"]["composed_output"].size(), 1u);
  for (Eigen::Index k = 0; k < 2; ++k)
    EXPECT_EQ(j["reduction"]["composed_output"][0][static_cast<size_t>(k)].get<double>(), q.composed_outputs[0].radii(k));
  EXPECT_EQ(j["reduction"]["composed_delta"][0][0].get<double>(), q.composed_delta(0, 0));
  EXPECT_EQ(j["reduction"]["interface_input_lower"][0].get<double>(), q.interface_inputs.lower(0));
  EXPECT_EQ(j["reduction"]["grid_input_lower"][0].get<double>(), q.grid_inputs.lower(0));
  EXPECT_EQ(j["reduction"]["grid_input_upper"][0].get<double>(), q.grid_inputs.upper(0));
  const auto synth = test::run_mlsr("synth " + path + " -o " + dir + "/p.h5 --json");
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  EXPECT_EQ(nlohmann::json::parse(synth.out)["bound_at_initial_state"].get<double>(),
            initial_decision(make_policy_table(s), *p.initial_state).lower_bound);
  std::filesystem::remove_all(dir);
}

// [layers_auto] with a box R_r (SPEC §13): the ε range ends where the composed output box fits a
// region — per output axis half the side less R_r's radius ε_r Σ_l |C_kl| w_l there, the smallest
// axis, the best region — not at the largest half-side less the scalar ε_r. On the toy with a weak
// back-coupling (A31 = 0.01) w_r's second output radius is about half its first, and both regions'
// narrow side is that axis (the goal widened to [0.5, 4] × [1, 3]).
TEST(ReductionCombinations, LayerSearchRangesOverTheComposedOutputBoxOfABoxReduction) {
  std::string text = coupled_problem();
  const std::string layers = "[[layers]]\nepsilon = 0.3\n";
  ASSERT_NE(text.find(layers), std::string::npos);
  text.replace(text.find(layers), layers.size(), "[layers_auto]\ncount = 1\nobjective = \"mean\"\nbudget_seconds = 20\n");
  const std::string goal = "[spec.regions.goal]\nlower = [1.0, 1.0]\nupper = [3.0, 3.0]";
  ASSERT_NE(text.find(goal), std::string::npos);
  text.replace(text.find(goal), goal.size(), "[spec.regions.goal]\nlower = [0.5, 1.0]\nupper = [4.0, 3.0]");
  Problem p = parse_problem(text);
  p.model.A(2, 0) = 0.01;
  const LayerSearchResult r = search_layers(p);
  ASSERT_TRUE(r.synthesis.reduction.has_value());
  const ReducedRelation& rel = r.synthesis.reduction->relation;
  ASSERT_EQ(rel.set.shape, RelationShape::box);
  const Eigen::MatrixXd& C = r.synthesis.reduction->model.C;
  double expected = -1.0, largest_half = 0.0;
  for (const Region& region : p.regions) {
    double smallest = 1e300;
    for (Eigen::Index k = 0; k < C.rows(); ++k) {
      const double radius = rel.epsilon * C.row(k).cwiseAbs().dot(rel.set.box);
      smallest = std::min(smallest, 0.5 * (region.box.upper(k) - region.box.lower(k)) - radius);
    }
    expected = std::max(expected, smallest);
    largest_half = std::max(largest_half, 0.5 * (region.box.upper - region.box.lower).minCoeff());
  }
  const double cover = largest_half;  // reduction.cover_epsilon's default in the search: the largest half-side
  std::printf("ε_r = %.4f, w_r = (%.3f, %.3f, %.3f): ε range [%.4f, %.4f], the scalar rule's end %.4f\n", rel.epsilon,
              rel.set.box(0), rel.set.box(1), rel.set.box(2), r.epsilon_low, r.epsilon_high, largest_half - rel.epsilon);
  EXPECT_NEAR(r.epsilon_high, std::min(cover, expected), 1e-12);
  EXPECT_GT(r.epsilon_high, largest_half - rel.epsilon + 0.05);  // wider than the scalar ε_r allowed
  EXPECT_GT(r.configurations[static_cast<size_t>(r.winner)].objective, 0.0);
}

}  // namespace
}  // namespace mlsr
