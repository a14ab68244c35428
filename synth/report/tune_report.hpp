// The report of `mlsr tune` and of the tuned Problem's .report from mlsr.tune (docs/python.md):
// the winner of the layer search (SPEC §13) — its objective, ε, δ, the relation (D, or a box's
// w), the layer count, how many configurations ran and in how long, the mean bound and the
// bound at the problem's initial state. One struct, one JSON.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "synth/search/layer_search.hpp"

namespace mlsr {

// A view of a finished search (it must outlive the report) and where its results went.
struct TuneReport {
  const LayerSearchResult* search = nullptr;
  std::string output;                          // the tuned problem file written
  std::optional<Eigen::VectorXd> initial_state;  // the input problem's [synthesis] initial_state
  std::string report;                          // the search report's markdown file ("" when none)
};

nlohmann::json to_json(const TuneReport& report);

}  // namespace mlsr
