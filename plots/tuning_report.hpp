// The report of the layer search (synth/search/layer_search.hpp): every evaluated
// configuration with ε, covers, δ table, bound, time and why it failed, as
// markdown (tuning.md) and JSON (tuning.json), plus the figure of
// plots/tuning_chart.hpp (tuning.png/.svg), all in one directory.
//
// JSON: {objective, winner, seconds, budget_seconds, budget_exhausted,
//        epsilon_range: [low, high], D, D_computed, sweep: [{epsilon, delta, feasible}],
//        configurations: [{index, stage, epsilon, cover: [null | {lower, upper}],
//        delta, evaluated, ranking, max_iterations, iterations, converged, objective,
//        bound_at_initial_state (null without x0), mean_bound, seconds, failure}]}
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "synth/search/layer_search.hpp"

namespace mlsr::plots {

nlohmann::json tuning_json(const LayerSearchResult& search);
std::string tuning_markdown(const LayerSearchResult& search, const std::string& problem_path,
                            const std::string& figure_png);

struct TuningReportFiles {
  std::string markdown, json, png;  // paths ("" for a figure not drawn: no gnuplot)
};

// Creates dir; draws the figure when gnuplot is available (else notes it in
// the markdown). Throws Error naming a file that cannot be written.
TuningReportFiles write_tuning_report(const std::string& dir, const LayerSearchResult& search,
                                      const std::string& problem_path, bool svg = true);

}  // namespace mlsr::plots
