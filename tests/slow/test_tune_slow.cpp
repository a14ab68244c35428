// `mlsr tune` on the car park as shipped (issue #35; slow: each runs the outer search's six
// variants to their end, ~10-20 s): tuned to at least the paper's layers' 0.4829, every variant
// reported, and `mlsr synth OUT.toml` reproduces the bound bit for bit (in process: the values
// and the policy); screening and early stopping keep the exhaustive evaluation's winner with
// the DP sweeps of both printed (counted, deterministic).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/search/variant_search.hpp"

namespace mlsr {
namespace {

using test::run_mlsr;
using test::source_path;

VariantSearchOptions exhaustive_or_not(bool cost_aware) {
  VariantSearchOptions o;
  o.budget_seconds = 1e4;  // large: every search runs to its end, never cut by time (deterministic)
  o.screen = o.early_stop = cost_aware;
  o.layers.sweep_points = 4;
  o.layers.synthesis.threads = 1;
  return o;
}

TEST(TuneCommand, TunesTheShippedCarParkAndSynthReproducesIt) {
  const std::string dir = test::make_temp_dir("tune_any");
  const std::string out = dir + "/out.toml";
  const auto tune = run_mlsr("tune '" + source_path("experiments/carpark1d.toml") + "' --budget 10 --threads 2 -o '" +
                             out + "' --json");
  ASSERT_EQ(tune.exit_code, 0) << tune.err;
  const auto tj = nlohmann::json::parse(tune.out);
  const double tuned = tj["bound_at_initial_state"].get<double>();
  EXPECT_GE(tuned, 0.4829);  // the paper's two layers (experiments/carpark1d.toml)
  ASSERT_EQ(tj["variants"].size(), 6u);
  for (const auto& v : tj["variants"]) {
    EXPECT_TRUE(v.contains("status") && v.contains("seconds") && v.contains("sweeps")) << v.dump();
    const std::string status = v["status"].get<std::string>();
    if (status != "winner" && status != "evaluated") {
      EXPECT_TRUE(v.contains("reason")) << v.dump();
    }
  }
  EXPECT_EQ(tj["variants"][tj["winner_variant"].get<size_t>()]["status"].get<std::string>(), "winner");
  EXPECT_EQ(tj["candidates"].size(), tj["configurations"].get<size_t>());
  const auto synth = run_mlsr("synth '" + out + "' -o '" + dir + "/p.h5' --threads 2 --json");
  ASSERT_EQ(synth.exit_code, 0) << synth.err;
  EXPECT_EQ(nlohmann::json::parse(synth.out)["bound_at_initial_state"].get<double>(), tuned);
  std::filesystem::remove_all(dir);
}

TEST(TuneCommand, WrittenVariantReproducesTheWinnerBitForBit) {
  const VariantSearchOptions o = exhaustive_or_not(true);
  const VariantSearchResult r = search_variants(load_problem(source_path("experiments/carpark1d.toml")), o);
  const Problem written = parse_problem(r.best.problem.source_text, "tuned.toml");
  EXPECT_FALSE(written.layers_auto);
  EXPECT_EQ(written.similarity_shape, r.input.similarity_shape);
  EXPECT_EQ(written.interface.feedback, r.best.problem.interface.feedback);
  SynthesisOptions so;
  so.threads = 1;
  const Synthesis s = synthesize(written, so);
  EXPECT_EQ(s.similarity.delta, r.best.synthesis.similarity.delta);
  EXPECT_EQ(s.dp.value, r.best.synthesis.dp.value);
  EXPECT_EQ(s.dp.input, r.best.synthesis.dp.input);
  EXPECT_GE(r.variants[static_cast<size_t>(r.winner)].objective, 0.4829);
}

TEST(TuneCommand, ScreeningAndEarlyStopKeepTheWinnerOnTheCarPark) {
  const Problem p = load_problem(source_path("experiments/carpark1d.toml"));
  const VariantSearchResult exhaustive = search_variants(p, exhaustive_or_not(false));
  const VariantSearchResult fast = search_variants(p, exhaustive_or_not(true));
  EXPECT_EQ(fast.winner, exhaustive.winner);
  EXPECT_EQ(fast.variants[static_cast<size_t>(fast.winner)].objective,
            exhaustive.variants[static_cast<size_t>(exhaustive.winner)].objective);
  EXPECT_EQ(fast.best.synthesis.dp.value, exhaustive.best.synthesis.dp.value);
  std::printf("car park: %lld DP sweeps with screening and early stop, %lld exhaustive\n",
              static_cast<long long>(fast.total_sweeps), static_cast<long long>(exhaustive.total_sweeps));
  // Issue #35's target: at most half the exhaustive evaluation's work (measured: 10026 of 32939 sweeps).
  EXPECT_LE(2 * fast.total_sweeps, exhaustive.total_sweeps);
}

}  // namespace
}  // namespace mlsr
