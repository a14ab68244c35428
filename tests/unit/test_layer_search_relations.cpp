// The layer search (SPEC §13) with the relations of SPEC §15: a box shape, the optimised
// interface (a box with a gain K_ij per pair) and a given K (ellipsoid, D fixed once). Each
// candidate is quantified by quantify_layers itself, so the winner's similarity is the one
// `synthesize` computes from the written problem, which states the relation (shape, feedback,
// margin, K as given; a computed box's w or the fixed D): re-synthesis reproduces the values
// bit for bit. The search never returns less than a configuration it evaluated in full, nor
// less than the hand-picked layer of experiments/unstable1d.toml. The optimised interface
// with the ellipsoid (K and D depend on layer 1's ε) is fixed once and written as given (with a
// reduction, at R_r's cover). `mlsr tune`
// and `mlsr synth` do the same through the command line.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/coupled3d_problem.hpp"
#include "support/test_support.hpp"
#include "synth/search/layer_search.hpp"
#include "synth/search/search_state.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

using test::read_file;
using test::source_path;

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// experiments/unstable1d.toml (box, feedback "optimised", margin 0.2) with [layers_auto].
std::string unstable_auto(const std::string& count, double budget) {
  return replaced(read_file(source_path("experiments/unstable1d.toml")), "[[layers]]\nepsilon = 0.05\n",
                  "[layers_auto]\ncount = " + count + "\nbudget_seconds = " + std::to_string(budget) + "\n");
}

double at_x0(const Synthesis& s, const Problem& p) {
  return initial_decision(make_policy_table(s), *p.initial_state).lower_bound;
}

// The tuned problem, read back and synthesised, is the search's winner exactly: relation,
// δ, gains and values; and the winner is not below any configuration evaluated in full by more
// than the cover tolerance (a cover, kept for a smaller DP, may cost up to that much).
void expect_reproduced(const Problem& input, const LayerSearchResult& r) {
  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  EXPECT_EQ(w.stage, "final");
  for (const auto& c : r.configurations)
    if (c.evaluated && !c.ranking && !c.capped) {
      EXPECT_LE(c.objective, w.objective + layer_search::cover_tolerance + 1e-12) << c.index << " " << c.stage;
    }
  const Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  EXPECT_FALSE(written.layers_auto);
  EXPECT_EQ(written.similarity_shape, input.similarity_shape);
  EXPECT_EQ(written.interface.feedback, r.problem.interface.feedback);
  EXPECT_EQ(written.interface.margin, input.interface.margin);
  ASSERT_EQ(written.layers.size(), w.epsilon.size());
  for (size_t i = 0; i < w.epsilon.size(); ++i) EXPECT_EQ(written.layers[i].epsilon, w.epsilon[i]);
  const Synthesis s = synthesize(written);
  EXPECT_EQ(s.similarity.set.shape, r.synthesis.similarity.set.shape);
  EXPECT_EQ(s.similarity.set.box, r.synthesis.similarity.set.box);
  EXPECT_EQ(s.similarity.delta, r.synthesis.similarity.delta);
  ASSERT_EQ(s.similarity.K.size(), r.synthesis.similarity.K.size());
  for (size_t i = 0; i < s.similarity.K.size(); ++i)
    for (size_t j = 0; j < s.similarity.K[i].size(); ++j) EXPECT_EQ(s.similarity.K[i][j], r.synthesis.similarity.K[i][j]);
  EXPECT_EQ(s.dp.value, r.synthesis.dp.value);
  EXPECT_EQ(s.dp.input, r.synthesis.dp.input);
  EXPECT_EQ(at_x0(s, input), w.bound_at_initial_state);
}

// The optimised ellipsoid's gain, fixed once: written as feedback = "given" with its K and D,
// which reproduce the winner.
void expect_gain_written_as_given(const Problem& input, const LayerSearchResult& r) {
  ASSERT_TRUE(r.gain_fixed);
  EXPECT_GT(r.K.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(r.problem.interface.feedback, FeedbackMode::given);
  const Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  ASSERT_TRUE(written.interface.K);
  EXPECT_EQ(*written.interface.K, r.K);
  ASSERT_TRUE(written.D);
  EXPECT_EQ(*written.D, r.D);
  expect_reproduced(input, r);
}

TEST(LayerSearchRelations, BoxShapeSearchesBoxPairsAndWritesTheBox) {
  std::string text = replaced(read_file(source_path("experiments/carpark1d_auto.toml")), "[similarity]\nD = [[1.0]]",
                              "[similarity]\nshape = \"box\"");
  text = replaced(text, "budget_seconds = 60", "budget_seconds = 20");
  const Problem p = parse_problem(text, "carpark_box_auto.toml");
  const LayerSearchResult r = search_layers(p);
  ASSERT_EQ(r.synthesis.similarity.set.shape, RelationShape::box);
  EXPECT_TRUE(r.box_computed);
  EXPECT_EQ(r.box, r.synthesis.similarity.set.box);
  EXPECT_EQ(r.D.size(), 0);
  // On the car park (C = 1) the default box is normalised to w = 1: its output set is the
  // interval ±ε, and ε_high is the ellipsoid's, half of p2 = [6, 10].
  ASSERT_EQ(r.box.size(), 1);
  EXPECT_NEAR(r.box(0), 1.0, 1e-12);
  EXPECT_NEAR(r.epsilon_high, 2.0, 1e-12);
  const Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  EXPECT_FALSE(written.D);
  ASSERT_TRUE(written.similarity_box);
  EXPECT_EQ(*written.similarity_box, r.box);
  expect_reproduced(p, r);
  // Not below the paper's hand-picked pair with the same box (0.399 at x0 = −8 for the ellipsoid).
  std::string hand = replaced(read_file(source_path("experiments/carpark1d.toml")), "[similarity]\n",
                              "[similarity]\nshape = \"box\"\n");
  const auto d = hand.find("D = [[1.0]]");
  if (d != std::string::npos) hand.erase(d, 11);
  const Problem hp = parse_problem(hand, "carpark_box.toml");
  EXPECT_GE(r.configurations[static_cast<size_t>(r.winner)].bound_at_initial_state, at_x0(synthesize(hp), hp));
}

TEST(LayerSearchRelations, OptimisedInterfaceSearchesAGainPerPair) {
  const Problem p = parse_problem(unstable_auto("2", 20.0), "unstable1d_auto.toml");
  ASSERT_EQ(p.interface.feedback, FeedbackMode::optimised);
  const LayerSearchResult r = search_layers(p);
  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  ASSERT_EQ(r.synthesis.similarity.K.size(), w.epsilon.size());
  EXPECT_GT(r.synthesis.similarity.K[0][0].cwiseAbs().maxCoeff(), 0.0) << "the gain is what makes δ = 0 possible";
  expect_reproduced(p, r);
  // The tuned layers are not worse than the hand-picked ε = 0.05 of unstable1d.toml.
  const Problem hand = load_problem(source_path("experiments/unstable1d.toml"));
  EXPECT_GE(w.bound_at_initial_state, at_x0(synthesize(hand), hand));
}

TEST(LayerSearchRelations, GivenGainFixesDOnTheClosedLoop) {
  std::string text = replaced(unstable_auto("1", 20.0), "[similarity]\nshape = \"box\"\n", "");
  text = replaced(text, "feedback = \"optimised\"", "feedback = \"given\"\nK = [[-1.0]]");
  const Problem p = parse_problem(text, "unstable1d_given_auto.toml");
  const LayerSearchResult r = search_layers(p);
  EXPECT_TRUE(r.D_computed);
  const Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  ASSERT_TRUE(written.D);
  EXPECT_EQ(*written.D, r.D);
  ASSERT_TRUE(written.interface.K);
  EXPECT_EQ(*written.interface.K, *p.interface.K);
  expect_reproduced(p, r);
}

// With [reduction] (SPEC §12): a box grid layer with the optimised interface on the combination
// toy (R_r a box); R_r is quantified once for grid layers up to cover_epsilon with the box's w.
TEST(LayerSearchRelations, BoxInterfaceWithAReduction) {
  std::string text = test::combination_problem("shape = \"box\"", 0.6,
                                               "[similarity]\nshape = \"box\"\n[interface]\nfeedback = \"optimised\"\n"
                                               "margin = [0.2]\n");
  text = replaced(text, "[[layers]]\nepsilon = 0.600000\n", "[layers_auto]\ncount = 1\nbudget_seconds = 20\n");
  const Problem p = parse_problem(text, "combo_auto.toml");
  const LayerSearchResult r = search_layers(p);
  ASSERT_TRUE(r.synthesis.reduction.has_value());
  EXPECT_EQ(r.synthesis.similarity.set.shape, RelationShape::box);
  expect_reproduced(p, r);
}

// `mlsr tune` (its read-back check includes the relation) and `mlsr synth` on the written file,
// through the command line, for the box with the optimised interface.
TEST(LayerSearchRelations, TuneCommandWritesABoxProblemThatSynthReproduces) {
  const std::string dir = test::make_temp_dir("tune_box");
  const std::string in = dir + "/in.toml", out = dir + "/out.toml";
  test::write_file(in, unstable_auto("2", 20.0));
  const auto tune = test::run_mlsr("tune '" + in + "' -o '" + out + "' --budget 10 --threads 2 --report '" + dir + "/report' --json");
  ASSERT_EQ(tune.exit_code, 0) << tune.err;
  const auto tj = nlohmann::json::parse(tune.out);
  EXPECT_EQ(tj["shape"].get<std::string>(), "box");
  EXPECT_EQ(tj["box"].size(), 1u);
  const std::string text = read_file(out);
  EXPECT_NE(text.find("shape = \"box\""), std::string::npos) << text;
  // (the interface is the winning variant's: the outer search also tries none and other margins)
  EXPECT_NE(text.find("box = "), std::string::npos) << text;
  const auto synth = test::run_mlsr("synth '" + out + "' -o '" + dir + "/p.h5' --json");
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  EXPECT_EQ(nlohmann::json::parse(synth.out)["bound_at_initial_state"].get<double>(),
            tj["bound_at_initial_state"].get<double>());
  EXPECT_NE(read_file(dir + "/report/tuning.md").find("box w computed once"), std::string::npos);
  std::filesystem::remove_all(dir);
}

// feedback "optimised" with the ellipsoid: K and D depend on layer 1's ε, so the search fixes them
// once (at ε_high) and writes feedback = "given" with that K and D, which reproduce the winner.
TEST(LayerSearchRelations, OptimisedEllipsoidGainIsFixedOnceAndWrittenAsGiven) {
  const Problem p = parse_problem(replaced(unstable_auto("2", 20.0), "[similarity]\nshape = \"box\"\n", ""),
                                  "unstable1d_ellipsoid_auto.toml");
  ASSERT_EQ(p.interface.feedback, FeedbackMode::optimised);
  const LayerSearchResult r = search_layers(p);
  expect_gain_written_as_given(p, r);
}

// With [reduction] the optimised ellipsoid's K and D are those of the synthesis prepared for R_r's
// cover (layer 1 at cover_epsilon), the D the cover was sized with; every candidate uses them as a
// given K with a given D, and the written problem (feedback = "given", K, D, cover_epsilon)
// reproduces the winner.
TEST(LayerSearchRelations, OptimisedEllipsoidWithAReductionIsFixedAtTheCover) {
  std::string text = test::combination_problem("shape = \"box\"", 0.6, "[interface]\nfeedback = \"optimised\"\nmargin = [0.2]\n");
  text = replaced(text, "[[layers]]\nepsilon = 0.600000\n", "[layers_auto]\ncount = 1\nbudget_seconds = 20\n");
  const Problem p = parse_problem(text, "combo_ellipsoid_auto.toml");
  const LayerSearchResult r = search_layers(p);
  ASSERT_TRUE(r.synthesis.reduction.has_value());
  expect_gain_written_as_given(p, r);
  const Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  ASSERT_TRUE(written.reduction && written.reduction->cover_epsilon);
  EXPECT_GT(r.configurations[static_cast<size_t>(r.winner)].bound_at_initial_state, 0.0);
}

}  // namespace
}  // namespace mlsr
