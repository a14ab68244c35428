// shape = "auto" and feedback = "auto" (SPEC §16, synth/pipeline/relation_choice.hpp): on an
// open-loop unstable 2-D system with one input per axis the automatic relation's bound is within
// 0.05 of the best of the four explicit combinations, each synthesised here (the independent
// check); the chosen relation is the explicit file's, field by field; a named shape or interface
// is kept (no choice made); bad values are clear errors naming the key and what is accepted; the
// info and synth reports carry the choice.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/relation_choice.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/report/info_report.hpp"
#include "support/test_support.hpp"
#include "synth/report/synth_report.hpp"

namespace mlsr {
namespace {

// x⁺ = diag(1.05, 1.04) x + 0.5 u + 0.1 w, y = x: unstable on both axes, one input per axis;
// from x0 = (−1, −1) reach the goal without leaving the safe box. `relation` is the
// [similarity] and [interface] text.
std::string unstable_2d(const std::string& relation) {
  return R"(name = "unstable2d"
[model]
A = [[1.05, 0.0], [0.0, 1.04]]
B = [[0.5, 0.0], [0.0, 0.5]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.1, 0.0], [0.0, 0.1]]
[state_space]
lower = [-2.0, -2.0]
upper = [2.0, 2.0]
cells = [30, 30]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [3, 3]
[spec]
formula = "safe U goal"
[spec.regions.safe]
lower = [-1.9, -1.9]
upper = [1.9, 1.9]
[spec.regions.goal]
lower = [0.8, 0.8]
upper = [1.8, 1.8]
[[layers]]
epsilon = 0.15
[synthesis]
initial_state = [-1.0, -1.0]
[verify]
horizon = 100
)" + relation;
}

double bound_at_x0(const Synthesis& s) {
  const PolicyTable table = make_policy_table(s);
  return summarize_policy(table).at_initial_state.value().lower_bound;
}

SynthesisOptions two_threads() {
  SynthesisOptions o;
  o.threads = 2;
  return o;
}

TEST(RelationChoice, AutoIsWithinPointZeroFiveOfTheBestExplicitCombination) {
  const auto start = std::chrono::steady_clock::now();
  const Problem automatic =
      parse_problem(unstable_2d("[similarity]\nshape = \"auto\"\n[interface]\nfeedback = \"auto\"\n"), "auto.toml");
  const Synthesis chosen = synthesize(automatic, two_threads());
  ASSERT_TRUE(chosen.relation_choice.has_value());
  const double auto_bound = bound_at_x0(chosen);
  std::printf("auto: %s → %.6f\n", chosen.relation_choice->reason.c_str(), auto_bound);
  double best = 0.0;
  for (const char* shape : {"ellipsoid", "box"})
    for (const char* feedback : {"none", "optimised"}) {
      const std::string interface = std::string(feedback) == "none" ? "" : "[interface]\nfeedback = \"optimised\"\nmargin = [0.3, 0.3]\n";
      const Problem p = parse_problem(unstable_2d("[similarity]\nshape = \"" + std::string(shape) + "\"\n" + interface), "x.toml");
      const Synthesis s = synthesize(p, two_threads());
      EXPECT_FALSE(s.relation_choice.has_value());  // a named relation is kept: no choice
      const double b = bound_at_x0(s);
      std::printf("explicit %s, %s: %.6f\n", shape, feedback, b);
      best = std::max(best, b);
    }
  EXPECT_GE(auto_bound, best - 0.05);
  EXPECT_GT(best, 0.5);  // the comparison means something: feedback pays here
  std::printf("test time %.2f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
}

TEST(RelationChoice, ChosenRelationIsTheExplicitFilesRelation) {
  const Problem automatic =
      parse_problem(unstable_2d("[similarity]\nshape = \"auto\"\n[interface]\nfeedback = \"auto\"\n"), "auto.toml");
  const GridSetup g = grid_setup(automatic);
  const RelationChoice c = choose_relation(automatic, g.model, g.grid, AbstractionMethod::separable);
  ASSERT_GE(c.chosen, 0);
  // Every candidate is reported: 2 shapes × (none + the margin ladder), each scored or failed.
  EXPECT_EQ(c.candidates.size(), 2u * (1u + std::size(relation_margin_fractions)));
  for (const RelationCandidate& r : c.candidates) {
    EXPECT_FALSE(r.verdict.empty());
    EXPECT_EQ(r.feasible, r.failure.empty()) << r.failure;
    EXPECT_LE(r.score, c.winner().score + relation_score_tie) << relation_candidate_text(r);
    if (!r.feasible) {
      EXPECT_EQ(r.verdict.rfind("failed: ", 0), 0u) << r.verdict;
    }
    // κ by hand: the ball of radius ε = 0.15 leaves 0.7 of the goal's width 1 per axis and 3.5
    // of the safe box's 3.8 (inside X's outputs [−2, 2]).
    if (r.feasible && r.shape == RelationShape::ellipsoid) {
      EXPECT_NEAR(r.label_kept(0), 0.7 * 0.7 * (3.5 / 3.8) * (3.5 / 3.8), 1e-12);
    }
    if (r.feasible) {
      EXPECT_NEAR(r.score, std::pow(1.0 - r.self_delta(0), c.steps) * r.label_kept(0), 1e-15);
    }
  }
  EXPECT_EQ(c.steps, 100);  // "safe U goal" is unbounded: verify.horizon
  const RelationCandidate& w = c.winner();
  EXPECT_EQ(w.verdict, "chosen");
  // Without feedback the unstable axes pay δ every step: the winner has an interface.
  EXPECT_EQ(w.feedback, FeedbackMode::optimised);
  const Problem resolved = with_relation(automatic, w);
  std::string explicit_text = "[similarity]\nshape = \"" + std::string(relation_shape_name(w.shape)) +
                              "\"\n[interface]\nfeedback = \"optimised\"\nmargin = [" + std::to_string(w.margin(0)) +
                              ", " + std::to_string(w.margin(1)) + "]\n";
  const Problem named = parse_problem(unstable_2d(explicit_text), "named.toml");
  EXPECT_FALSE(relation_is_auto(resolved));
  EXPECT_EQ(resolved.similarity_shape, named.similarity_shape);
  EXPECT_EQ(resolved.interface.feedback, named.interface.feedback);
  EXPECT_TRUE(resolved.interface.margin.isApprox(named.interface.margin, 1e-6));
  EXPECT_TRUE(resolved.input_space.lower.isApprox(named.input_space.lower, 1e-6));
  EXPECT_TRUE(resolved.input_space.upper.isApprox(named.input_space.upper, 1e-6));
  EXPECT_EQ(resolved.interface.actuator.lower, named.interface.actuator.lower);
  EXPECT_EQ(resolved.interface.actuator.upper, named.interface.actuator.upper);
}

TEST(RelationChoice, NamedShapeOrInterfaceIsKept) {
  // Only the "auto" half is chosen: the named box stays, the named interface stays.
  const Problem shape_named =
      parse_problem(unstable_2d("[similarity]\nshape = \"box\"\n[interface]\nfeedback = \"auto\"\n"), "a.toml");
  const GridSetup g = grid_setup(shape_named);
  const RelationChoice a = choose_relation(shape_named, g.model, g.grid, AbstractionMethod::separable);
  for (const RelationCandidate& r : a.candidates) EXPECT_EQ(r.shape, RelationShape::box);
  const Problem interface_named = parse_problem(unstable_2d("[similarity]\nshape = \"auto\"\n"), "b.toml");
  const RelationChoice b = choose_relation(interface_named, g.model, g.grid, AbstractionMethod::separable);
  ASSERT_EQ(b.candidates.size(), 2u);
  for (const RelationCandidate& r : b.candidates) EXPECT_EQ(r.feedback, FeedbackMode::none);
  // The paper's car park names no relation: nothing is chosen, the ellipsoid stays.
  const Problem carpark = load_problem(test::source_path("experiments/carpark1d.toml"));
  EXPECT_FALSE(relation_is_auto(carpark));
  EXPECT_EQ(carpark.similarity_shape, RelationShape::ellipsoid);
  EXPECT_EQ(carpark.interface.feedback, FeedbackMode::none);
}

void expect_error(const std::string& relation, const std::string& key, const std::string& what) {
  try {
    parse_problem(unstable_2d(relation), "bad.toml");
    ADD_FAILURE() << "accepted: " << relation;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("key '" + key + "'"), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  }
}

TEST(RelationChoice, BadValuesAreClearErrors) {
  expect_error("[similarity]\nshape = \"auto \"\n", "similarity.shape", "\"auto\" (chosen by mlsr)");
  expect_error("[similarity]\nshape = \"Auto\"\n", "similarity.shape", "\"box\"");
  expect_error("[interface]\nfeedback = \"automatic\"\n", "interface.feedback", "\"auto\" (chosen by mlsr)");
  expect_error("[similarity]\nshape = \"auto\"\nD = [[1.0, 0.0], [0.0, 1.0]]\n", "similarity.D", "fixes the shape");
  expect_error("[similarity]\nshape = \"auto\"\nbox = [1.0, 1.0]\n", "similarity.box", "fixes the shape");
  expect_error("[interface]\nfeedback = \"auto\"\nK = [[0.0, 0.0], [0.0, 0.0]]\n", "interface.K", "without feedback = \"given\"");
  expect_error("[interface]\nfeedback = \"auto\"\nmargin = [1.0, 0.1]\n", "interface.margin", "half the input range");
  // A given margin with "auto" is the optimised candidates' margin; U stays whole until the choice.
  const Problem p = parse_problem(unstable_2d("[interface]\nfeedback = \"auto\"\nmargin = [0.2, 0.2]\n"), "ok.toml");
  EXPECT_TRUE(p.interface.feedback_auto);
  EXPECT_EQ(p.input_space.lower(0), -1.0);
  const Problem layered = parse_problem(unstable_2d(""), "ok.toml");
  std::string text = unstable_2d("[similarity]\nshape = \"auto\"\n");
  text.replace(text.find("[[layers]]\nepsilon = 0.15\n"), 26, "[layers_auto]\ncount = 1\n");
  try {
    parse_problem(text, "layers_auto.toml");
    ADD_FAILURE() << "auto accepted with [layers_auto]";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("[layers_auto]"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(relation_is_auto(layered));
}

TEST(RelationChoice, InfoAndSynthReportsCarryTheChoice) {
  const Problem automatic =
      parse_problem(unstable_2d("[similarity]\nshape = \"auto\"\n[interface]\nfeedback = \"auto\"\n"), "auto.toml");
  const nlohmann::json info = to_json(info_report(automatic));
  ASSERT_TRUE(info.contains("relation_choice")) << info.dump(1);
  const nlohmann::json& c = info["relation_choice"];
  EXPECT_TRUE(c["shape_auto"].get<bool>());
  EXPECT_TRUE(c["feedback_auto"].get<bool>());
  EXPECT_EQ(c["candidates"].size(), 2u * (1u + std::size(relation_margin_fractions)));
  EXPECT_EQ(c["candidates"][c["chosen"].get<size_t>()]["verdict"], "chosen");
  EXPECT_EQ(info["layer_relations"][0]["feedback"], "optimised");  // the chosen relation, named
  EXPECT_NE(info["relation"].get<std::string>().find("optimised"), std::string::npos);
  // The synthesis reports the same choice.
  SynthesisOptions o = two_threads();
  const Synthesis s = synthesize(automatic, o);
  const PolicyTable table = make_policy_table(s);
  const nlohmann::json j = to_json(SynthReport{&s, &table, "", {}, 2, 1});
  ASSERT_TRUE(j.contains("relation_choice"));
  EXPECT_EQ(j["relation_choice"]["reason"], c["reason"]);
  EXPECT_EQ(j["relation_choice"]["chosen"], c["chosen"]);
}

}  // namespace
}  // namespace mlsr
