// The report of `mlsr tune` and of the tuned Problem's .report from mlsr.tune (docs/python.md):
// the winner of the layer search (SPEC §13) — its objective, ε, δ, the relation (D, or a box's
// w), the layer count, how many configurations ran and in how long, the mean bound and the
// bound at the problem's initial state; with the outer search (variant_search.hpp) every variant
// and the winning variant's every candidate. One struct, one JSON.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "synth/search/layer_search.hpp"
#include "synth/search/variant_search.hpp"

namespace mlsr {

// A view of a finished search (it must outlive the report) and where its results went.
struct TuneReport {
  const LayerSearchResult* search = nullptr;
  std::string output;                          // the tuned problem file written
  std::optional<Eigen::VectorXd> initial_state;  // the input problem's [synthesis] initial_state
  std::string report;                          // the search report's markdown file ("" when none)
  // The outer search (`mlsr tune`): every variant tried, its cost, its bound or why it was
  // dropped; with it also the winning variant's candidates (cost, bound, upper bound, why dropped).
  const VariantSearchResult* variants = nullptr;
  // The layer count asked for: layers_auto.count (0: "auto"), 2 when the file has no [layers_auto].
  // A fixed count is the most the search adds; the budget may leave fewer (`epsilon`'s size).
  int layers_requested = 2;
};

// The layer count a `mlsr tune` of this input asks for (see TuneReport::layers_requested).
int requested_layer_count(const Problem& input);

nlohmann::json to_json(const TuneReport& report);

}  // namespace mlsr
