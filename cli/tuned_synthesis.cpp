#include "cli/tuned_synthesis.hpp"

#include <cstdio>

#include "cli/mpi_session.hpp"
#include "plots/tuning_report.hpp"

namespace mlsr::cli {
namespace {

// The layer search in this process: logs the winner, writes the report when asked.
LayerSearchResult search_here(const Problem& problem, const SynthesisOptions& options, const std::string& report_dir) {
  LayerSearchOptions so;
  so.synthesis = options;
  LayerSearchResult result = search_layers(problem, so);
  const auto& w = result.configurations[static_cast<size_t>(result.winner)];
  std::fprintf(stderr, "mlsr: [layers_auto] chose %zu layer(s) after %zu configurations in %.1f s: objective %.6f\n",
               w.epsilon.size(), result.configurations.size(), result.seconds, w.objective);
  if (!report_dir.empty()) {
    const auto files = plots::write_tuning_report(report_dir, result, problem.source_path);
    std::fprintf(stderr, "mlsr: layer search report: %s\n", files.markdown.c_str());
  }
  return result;
}

}  // namespace

Synthesis synthesize_problem(const Problem& problem, const SynthesisOptions& options, const std::string& report_dir) {
  if (!problem.layers_auto) return synthesize(problem, options);
  Communicator* comm = options.communicator;
  if (!comm) return std::move(search_here(problem, options, report_dir).synthesis);
  // Under mpirun: rank 0 searches alone, in one process (the search's DPs are not distributed;
  // its memory check is that of the whole problem in one process), while the other ranks wait
  // in the broadcast; an error there ends every rank (main's abort). Then every rank
  // synthesises the written problem, distributed: the policy file is the one-process
  // `mlsr synth` of that problem's text (recorded as /@problem), and so the one-process run's of
  // this [layers_auto] problem but for that text's header when the search chose the same layers
  // (with progress_slack = 0: a distributed run does not apply the progress optimisation).
  std::string tuned_text;
  if (comm->rank() == 0) {
    SynthesisOptions alone = options;
    alone.communicator = nullptr;
    // Not the search's own final DP: with a checkpoint of one process there, the distributed
    // final would find a checkpoint of the other kind. The search restarts on a resume anyway.
    alone.checkpoint_dir.clear();
    tuned_text = search_here(problem, alone, report_dir).problem.source_text;  // its synthesis freed here
    if (options.progress)
      std::fprintf(stderr, "mlsr: [layers_auto] the chosen layers' synthesis, distributed over %d processes\n",
                   comm->size());
  }
  tuned_text = broadcast_from_root(tuned_text);
  return synthesize(parse_problem(tuned_text, problem.source_path), options);
}

}  // namespace mlsr::cli
