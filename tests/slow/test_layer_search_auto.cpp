// count = "auto" on the paper's car park (SPEC §13): within the 60 s budget it does at
// least as well as count = 2 (its greedy path passes through the same two-layer set)
// and reaches the paper's optimised pair (0.399 at x0 = −8).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr {
namespace {

Problem carpark(const std::string& count) {
  std::string text = test::read_file(test::source_path("experiments/carpark1d_auto.toml"));
  text.replace(text.find("count = 2"), 9, "count = " + count);
  return parse_problem(text, "carpark1d_auto.toml");
}

TEST(LayerSearchAuto, CarparkAutoCountDoesAtLeastAsWellAsTwo) {
  const LayerSearchResult two = search_layers(carpark("2"));
  const LayerSearchResult any = search_layers(carpark("\"auto\""));
  const auto& w2 = two.configurations[static_cast<size_t>(two.winner)];
  const auto& wa = any.configurations[static_cast<size_t>(any.winner)];
  std::printf("count 2: %.6f (%zu configurations, %.1f s); auto: %.6f with %zu layers (%zu configurations, %.1f s)\n",
              w2.objective, two.configurations.size(), two.seconds, wa.objective, wa.epsilon.size(),
              any.configurations.size(), any.seconds);
  EXPECT_GE(wa.objective, 0.399);
  EXPECT_GE(wa.objective, w2.objective - 1e-9);
  EXPECT_LE(any.seconds, 60.0 + 5.0);
}

}  // namespace
}  // namespace mlsr
