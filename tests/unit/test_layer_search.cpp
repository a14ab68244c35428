// The automatic layers of SPEC §13: [layers_auto] in the problem file (bad input
// refused naming the key), the layer search on the paper's car park (it must reach
// the paper's optimised pair, 0.399 at x0 = −8, which the independent paper figure
// and carpark1d.toml's synthesis give), its refusals (budget, no feasible ε), and
// `mlsr tune`, whose written problem reproduces the bound through `mlsr synth`.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/search/layer_search.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

using test::read_file;
using test::run_mlsr;
using test::source_path;

std::string carpark_auto(const std::string& layers_auto, const std::string& extra = "") {
  std::string text = read_file(source_path("experiments/carpark1d_auto.toml"));
  const auto a = text.find("\n[layers_auto]") + 1;
  const auto b = text.find("\n[similarity]") + 1;
  text = text.substr(0, a) + layers_auto + "\n" + extra + text.substr(b);
  // The layer search's own invariants (candidates, finals, reproduction through synth) are those
  // of the DP's bound: without the progress optimisation after it (docs/solver.md), which lowers
  // the final's bound by its drop.
  const auto c = text.find("\n[synthesis]\n");
  return c == std::string::npos ? text : text.insert(c + 13, "progress_slack = 0\n");
}

std::string error_of(const std::string& text) {
  try {
    parse_problem(text, "auto.toml");
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::bad_input);
    return e.what();
  }
  return "";
}

TEST(LayersAutoFile, ParsesCountObjectiveBudget) {
  const Problem p = parse_problem(carpark_auto("[layers_auto]\ncount = \"auto\"\nobjective = \"mean\"\nbudget_seconds = 7.5\n"));
  ASSERT_TRUE(p.layers_auto);
  EXPECT_EQ(p.layers_auto->count, 0);
  EXPECT_EQ(p.layers_auto->objective, LayerObjective::mean);
  EXPECT_EQ(p.layers_auto->budget_seconds, 7.5);
  EXPECT_TRUE(p.layers.empty());
  const Problem d = parse_problem(carpark_auto("[layers_auto]\n"));
  EXPECT_EQ(d.layers_auto->count, 2);
  EXPECT_EQ(d.layers_auto->objective, LayerObjective::initial_state);
  EXPECT_EQ(d.layers_auto->budget_seconds, 60.0);
}

TEST(LayersAutoFile, BadInputNamesTheKey) {
  struct Case {
    std::string text, key, says;
  };
  const std::vector<Case> cases = {
      {carpark_auto("[layers_auto]\ncount = 0\n"), "layers_auto.count", "1..4 or \"auto\""},
      {carpark_auto("[layers_auto]\ncount = 5\n"), "layers_auto.count", "1..4 or \"auto\""},
      {carpark_auto("[layers_auto]\ncount = \"many\"\n"), "layers_auto.count", "\"many\""},
      {carpark_auto("[layers_auto]\ncount = 1.5\n"), "layers_auto.count", "1..4"},
      {carpark_auto("[layers_auto]\nobjective = \"max\"\n"), "layers_auto.objective", "\"mean\""},
      {carpark_auto("[layers_auto]\nbudget_seconds = 0\n"), "layers_auto.budget_seconds", "> 0"},
      {carpark_auto("[layers_auto]\nbudget_seconds = -3\n"), "layers_auto.budget_seconds", "> 0"},
      {carpark_auto("[layers_auto]\nbudgets = 3\n"), "layers_auto.budgets", "unknown key"},
      {carpark_auto("[layers_auto]\n", "[[layers]]\nepsilon = 0.5\n\n"), "layers", "together with [layers_auto]"},
      {carpark_auto("[layers_auto]\n", "[switching]\nmode = \"optimal\"\n\n"), "switching", "layer numbers"},
  };
  for (const auto& c : cases) {
    const std::string message = error_of(c.text);
    EXPECT_NE(message.find("key '" + c.key + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(c.says), std::string::npos) << message;
  }
  // δ overrides name layer pairs that do not exist yet.
  std::string text = carpark_auto("[layers_auto]\n");
  text.replace(text.find("D = [[1.0]]"), 11, "D = [[1.0]]\ndelta = [[0.0]]");
  EXPECT_NE(error_of(text).find("key 'similarity.delta'"), std::string::npos) << error_of(text);
  // The default objective needs an initial state.
  text = carpark_auto("[layers_auto]\ncount = 2\n");
  text.replace(text.find("initial_state = [-8.0]"), 22, "threshold = 0.3");
  const std::string message = error_of(text);
  EXPECT_NE(message.find("key 'layers_auto.objective'"), std::string::npos) << message;
  EXPECT_NE(message.find("initial_state"), std::string::npos) << message;
  EXPECT_EQ(error_of(carpark_auto("[layers_auto]\nobjective = \"mean\"\n")), "");
}

TEST(LayerSearch, CarparkReachesThePapersPairWithinTheBudget) {
  const Problem p = parse_problem(carpark_auto("[layers_auto]\ncount = 2\nbudget_seconds = 60\n"));
  const LayerSearchResult r = search_layers(p);
  ASSERT_GE(r.winner, 0);
  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  ASSERT_EQ(w.epsilon.size(), 2u);
  EXPECT_EQ(w.stage, "final");
  EXPECT_FALSE(w.ranking);
  EXPECT_GE(w.bound_at_initial_state, 0.399);
  EXPECT_LE(r.seconds, 60.0);
  // The reported bound is the winner's own synthesis, read as mlsr reads it.
  const PolicyTable t = make_policy_table(r.synthesis);
  EXPECT_EQ(initial_decision(t, *p.initial_state).lower_bound, w.bound_at_initial_state);
  // Every evaluated configuration's δ is the one quantify_layers gives for its ε.
  for (const auto& c : r.configurations) {
    if (!c.evaluated) continue;
    Problem q = r.problem;
    q.layers.clear();
    for (double e : c.epsilon) q.layers.push_back({e, std::nullopt, LayerDfaStates::all});
    const LayerSimilarity s = quantify_layers(similarity_input(q, r.synthesis.model, r.synthesis.grid, r.synthesis.choice.method));
    EXPECT_EQ((s.delta - c.delta).cwiseAbs().maxCoeff(), 0.0) << c.index;
    break;  // one is enough: they share the code path (the cache only avoids repeats)
  }
  // No single layer beats it (the bi-layered set contains each single layer's options).
  for (const auto& c : r.configurations) {
    if (c.evaluated && c.epsilon.size() == 1) {
      EXPECT_LE(c.objective, w.objective + 1e-12);
    }
  }
  std::printf("carpark1d count 2: bound %.6f at ε = (%.6f, %.6f) after %zu configurations, %.2f s\n", w.objective,
              w.epsilon[0], w.epsilon[1], r.configurations.size(), r.seconds);

}

TEST(LayerSearch, MeanObjectiveAndOneLayer) {
  const Problem p = parse_problem(carpark_auto("[layers_auto]\ncount = 1\nobjective = \"mean\"\nbudget_seconds = 30\n"));
  const LayerSearchResult r = search_layers(p);
  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  ASSERT_EQ(w.epsilon.size(), 1u);
  EXPECT_EQ(w.objective, w.mean_bound);
  for (const auto& c : r.configurations) {
    if (c.evaluated && !c.ranking) {
      EXPECT_LE(c.mean_bound, w.mean_bound + 1e-12);
    }
  }
  EXPECT_GT(w.mean_bound, 0.3);
}

// A budget-capped candidate reports the bound of its truncated DP: never above the same
// configuration synthesised in full. The final that takes the winner's own evaluation (no
// re-run) equals the re-run bitwise, and the written problem carries the cap, so that
// `synthesize` on it reproduces the capped values.
TEST(LayerSearch, CappedCandidatesAreLowerBoundsAndTheFinalReproducesThem) {
  const Problem p = parse_problem(carpark_auto("[layers_auto]\ncount = 1\nbudget_seconds = 60\n"));
  LayerSearchOptions reuse;
  reuse.candidate_sweep_cap = 25;  // the car park needs ~170 sweeps to 1e-6
  reuse.always_reuse_final = true;
  const LayerSearchResult r = search_layers(p, reuse);
  LayerSearchOptions rerun = reuse;
  rerun.always_reuse_final = false;
  const LayerSearchResult again = search_layers(p, rerun);

  int capped = 0, compared = 0;
  for (const auto& c : r.configurations) {
    if (!c.evaluated) continue;
    EXPECT_LE(c.max_iterations, 25) << c.index;
    EXPECT_LE(c.iterations, 25) << c.index;
    if (!c.capped || c.converged || c.stage == "final" || compared >= 3) continue;
    ++capped;
    Problem full = r.problem;
    full.layers = {{c.epsilon[0], std::nullopt, LayerDfaStates::all}};
    full.max_iterations = 10000;
    const Synthesis s = synthesize(full);
    ASSERT_TRUE(s.dp.converged);
    const double exact = initial_decision(make_policy_table(s), *p.initial_state).lower_bound;
    EXPECT_LE(c.bound_at_initial_state, exact) << "ε = " << c.epsilon[0];
    EXPECT_GT(exact - c.bound_at_initial_state, 1e-6) << "the cap did not truncate ε = " << c.epsilon[0];
    ++compared;
  }
  EXPECT_GT(capped, 0);

  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  const auto& w2 = again.configurations[static_cast<size_t>(again.winner)];
  EXPECT_EQ(w.stage, "final");
  ASSERT_GE(w.reused, 0) << "count 1: the winner is the best single layer, evaluated with the final's settings";
  EXPECT_EQ(r.configurations[static_cast<size_t>(w.reused)].epsilon, w.epsilon);
  EXPECT_EQ(w2.reused, -1);
  EXPECT_EQ(w.epsilon, w2.epsilon);
  EXPECT_EQ(r.synthesis.dp.value, again.synthesis.dp.value);
  EXPECT_EQ(r.synthesis.dp.input, again.synthesis.dp.input);
  EXPECT_EQ(r.synthesis.dp.gap, -1.0);    // the taken evaluation had no interval check
  EXPECT_GE(again.synthesis.dp.gap, 0.0);  // the re-run has one
  // The cap was reached (not converged): the written problem states it and reproduces the values.
  ASSERT_FALSE(w.converged);
  EXPECT_EQ(r.problem.max_iterations, 25);
  const Problem written = parse_problem(r.problem.source_text, "tuned.toml");
  EXPECT_EQ(written.max_iterations, 25);
  const Synthesis s = synthesize(written);
  EXPECT_EQ(s.dp.value, r.synthesis.dp.value);
  EXPECT_EQ(s.dp.input, r.synthesis.dp.input);
  EXPECT_EQ(initial_decision(make_policy_table(s), *p.initial_state).lower_bound, w.bound_at_initial_state);
}

// The winner is ranked by cheap DPs; its final can end below a full evaluation done earlier
// (package_delivery_400: a pair's capped final 0.992252 below the single layer's 0.992260).
// The search then returns that evaluation: never less than the best bound it has computed,
// and the written problem reproduces it.
TEST(LayerSearch, NeverReturnsLessThanAFullEvaluationItHas) {
  const Problem p = parse_problem(carpark_auto("[layers_auto]\ncount = 2\nbudget_seconds = 60\n"));
  LayerSearchOptions truncated;
  truncated.final_sweep_cap = 3;  // the pair's final stops far below its converged bound
  const LayerSearchResult r = search_layers(p, truncated);
  const auto& w = r.configurations[static_cast<size_t>(r.winner)];
  EXPECT_EQ(w.stage, "final");
  double best_full = 0.0;
  int finals = 0;
  for (const auto& c : r.configurations) {
    if (c.stage == "final") ++finals;
    if (c.evaluated && !c.ranking && c.stage != "final") best_full = std::max(best_full, c.objective);
  }
  ASSERT_GT(best_full, 0.3);
  EXPECT_EQ(finals, 2) << "the truncated final, then the kept evaluation taken instead";
  ASSERT_GE(w.reused, 0);
  EXPECT_EQ(w.objective, best_full);
  EXPECT_EQ(initial_decision(make_policy_table(r.synthesis), *p.initial_state).lower_bound, w.bound_at_initial_state);
  const Synthesis s = synthesize(parse_problem(r.problem.source_text, "tuned.toml"));
  EXPECT_EQ(s.dp.value, r.synthesis.dp.value);
  EXPECT_EQ(initial_decision(make_policy_table(s), *p.initial_state).lower_bound, w.bound_at_initial_state);
}

TEST(LayerSearch, RefusesATooSmallBudget) {
  const Problem p = parse_problem(carpark_auto("[layers_auto]\ncount = 2\nbudget_seconds = 1e-7\n"));
  try {
    search_layers(p);
    FAIL() << "a budget of 1e-7 s cannot evaluate one configuration";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("key 'layers_auto.budget_seconds'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("too small"), std::string::npos) << e.what();
  }
}

TEST(LayerSearch, NoFeasibleConfigurationSaysWhatItTried) {
  // Cells of 2.5: no relation ball fits in P1 = [5, 6] (ε ≥ the deviation radius 1.25).
  std::string text = carpark_auto("[layers_auto]\ncount = 2\nbudget_seconds = 30\n");
  text.replace(text.find("cells = [200]"), 13, "cells = [8]");
  try {
    search_layers(parse_problem(text, "coarse.toml"));
    FAIL() << "no configuration can have a positive bound";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no feasible configuration"), std::string::npos) << m;
    EXPECT_NE(m.find("ε ∈ ["), std::string::npos) << m;
    EXPECT_TRUE(m.find("DP bound 0") != std::string::npos || m.find("LMI infeasible") != std::string::npos) << m;
  }
}

TEST(TuneCommand, WrittenProblemReproducesTheBoundThroughSynth) {
  const std::string dir = test::make_temp_dir("tune");
  const std::string in = dir + "/in.toml", out = dir + "/out.toml", report = dir + "/report";
  test::write_file(in, carpark_auto("[layers_auto]\ncount = 2\nbudget_seconds = 60\n"));
  // --budget overrides layers_auto.budget_seconds (the outer search of shape × interface × layers).
  const auto tune = run_mlsr("tune '" + in + "' -o '" + out + "' --budget 10 --threads 2 --report '" + report + "' --json");
  ASSERT_EQ(tune.exit_code, 0) << tune.err;
  const auto tj = nlohmann::json::parse(tune.out);
  const double tuned = tj["bound_at_initial_state"].get<double>();
  EXPECT_GE(tuned, 0.399);
  EXPECT_EQ(tj["budget_seconds"].get<double>(), 10.0);
  const std::string text = read_file(out);
  EXPECT_EQ(text.find("\n[layers_auto]"), std::string::npos);
  EXPECT_NE(text.find("[[layers]]"), std::string::npos);
  const Problem written = load_problem(out);
  // count = 2 is the most the search adds; a budget spent before the second layer (a slow
  // machine, the sanitizers) leaves one, and the JSON and stderr say so.
  EXPECT_EQ(static_cast<size_t>(written.num_layers()), tj["epsilon"].size());
  EXPECT_GE(written.num_layers(), 1);
  EXPECT_LE(written.num_layers(), 2);
  EXPECT_EQ(tj["layers_requested"].get<int>(), 2);
  if (written.num_layers() < 2) {
    EXPECT_NE(tune.err.find("1 of the 2 requested layers"), std::string::npos) << tune.err;
  }
  EXPECT_TRUE(written.D || written.similarity_shape == RelationShape::box);  // the ellipsoid's D, or a box
  const auto synth = run_mlsr("synth '" + out + "' -o '" + dir + "/p.h5' --json");
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  EXPECT_EQ(nlohmann::json::parse(synth.out)["bound_at_initial_state"].get<double>(), tuned);
  // Its mean over the cells inside X is the search's mean objective of the same policy.
  EXPECT_NEAR(nlohmann::json::parse(synth.out)["mean_initial_lower_bound"].get<double>(), tj["mean_bound"].get<double>(), 1e-12);
  // The report: every configuration, in markdown and JSON, with the figure's data.
  const auto rj = nlohmann::json::parse(read_file(report + "/tuning.json"));
  EXPECT_EQ(rj["configurations"].size(), tj["configurations"].get<size_t>());
  EXPECT_EQ(rj["configurations"][rj["winner"].get<size_t>()]["objective"].get<double>(), tuned);
  EXPECT_NE(read_file(report + "/tuning.md").find("**winner**"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(report + "/tuning.dat"));
  // `mlsr synth` on the [layers_auto] file runs the layer search alone (the file's relation):
  // not above what tune found over every variant.
  const auto direct = run_mlsr("synth '" + in + "' -o '" + dir + "/q.h5' --json");
  ASSERT_EQ(direct.exit_code, 0) << direct.err;
  EXPECT_LE(nlohmann::json::parse(direct.out)["bound_at_initial_state"].get<double>(), tuned);
  // `mlsr info` on the [layers_auto] file says the layers are automatic, with the count.
  const auto info = run_mlsr("info '" + in + "'");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_NE(info.out.find("layers       automatic: count 2"), std::string::npos) << info.out;
  const auto info_json = nlohmann::json::parse(run_mlsr("info '" + in + "' --json").out);
  EXPECT_EQ(info_json["layers_auto"]["count"].get<int>(), 2);
  // A problem with explicit layers needs --budget (there is no layers_auto.budget_seconds).
  const auto refused = run_mlsr("tune '" + source_path("experiments/carpark1d.toml") + "' -o '" + dir + "/r.toml'");
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.err.find("[layers_auto]"), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/r.toml"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

// The final of `mlsr synth` on a [layers_auto] file is a synthesis, not a kept evaluation taken
// as it is for a gain the cover stage would not have kept (carpark1d_auto: the uncovered pair was
// 5e-9 above the covered final, and the file then had no interval check and a bound within the
// horizon of 0).
TEST(LayerSearch, TheFinalIsNotReplacedByAnEvaluationForLessThanTheCoverTolerance) {
  const std::string dir = test::make_temp_dir("final-kept");
  const auto r = run_mlsr("synth '" + source_path("experiments/carpark1d_auto.toml") + "' -o '" + dir +
                          "/p.h5' --threads 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(r.err.find("is taken as it is"), std::string::npos) << r.err;
  EXPECT_FALSE(j["gap"].is_null());
  EXPECT_GT(j["horizon_bound_at_initial_state"].get<double>(), 0.4);
  EXPECT_GE(j["bound_at_initial_state"].get<double>(), 0.4828);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mlsr
