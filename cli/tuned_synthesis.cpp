#include "cli/tuned_synthesis.hpp"

#include <cstdio>

#include "plots/tuning_report.hpp"

namespace mlsr::cli {

Synthesis synthesize_problem(const Problem& problem, const SynthesisOptions& options, const std::string& report_dir) {
  if (!problem.layers_auto) return synthesize(problem, options);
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
  return std::move(result.synthesis);
}

}  // namespace mlsr::cli
