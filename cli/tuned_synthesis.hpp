// Synthesis for the subcommands: a problem with [layers_auto] runs the layer
// search (synth/search/layer_search.hpp) first and synthesises its winner; with a
// report directory, the search's report (plots/tuning_report.hpp) goes there. Under mpirun
// (options.communicator) rank 0 runs the search alone, in one process, and every rank then
// synthesises the written problem distributed (docs/distributed.md).
#pragma once

#include <string>

#include "synth/search/layer_search.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr::cli {

// report_dir "": no report. Logs the search's winner on stderr. Collective under mpirun.
Synthesis synthesize_problem(const Problem& problem, const SynthesisOptions& options,
                             const std::string& report_dir = "");

}  // namespace mlsr::cli
