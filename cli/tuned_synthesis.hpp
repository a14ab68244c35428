// Synthesis for the subcommands: a problem with [layers_auto] runs the layer
// search (synth/search/layer_search.hpp) first and synthesises its winner; with a
// report directory, the search's report (plots/tuning_report.hpp) goes there.
#pragma once

#include <string>

#include "synth/search/layer_search.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr::cli {

// report_dir "": no report. Logs the search's winner on stderr.
Synthesis synthesize_problem(const Problem& problem, const SynthesisOptions& options,
                             const std::string& report_dir = "");

}  // namespace mlsr::cli
