// `mlsr tune IN.toml -o OUT.toml [--report DIR] [--threads N] [--memory-limit GIB] [--json]`:
// the layer search of a [layers_auto] problem (SPEC §13, docs/tuning.md); writes the
// winner as a plain problem file (explicit [[layers]], covers, similarity.D or a box's w,
// abstraction.method) atomically, so that `mlsr synth OUT.toml` reproduces the
// bound without the search. The written file is read back and checked first.

#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/core/error.hpp"
#include "plots/tuning_report.hpp"
#include "synth/report/tune_report.hpp"
#include "synth/search/tuned_problem_file.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr::cli {

void add_tune_command(CLI::App& app, int& exit_code) {
  struct Options {
    std::string problem, output, report;
    int threads = 0;
    double memory_limit_gib = 0;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand("tune", "Choose the layers of a [layers_auto] problem and write them as a plain problem file");
  sub->add_option("PROBLEM", o->problem, "problem file with [layers_auto] (TOML)")->required();
  sub->add_option("-o,--output", o->output, "problem file to write, with explicit [[layers]] (TOML)")->required();
  sub->add_option("--report", o->report, "directory for the search report (tuning.md, tuning.json, figure)");
  sub->add_option("--threads", o->threads, "OpenMP threads (default: all cores)")->check(CLI::NonNegativeNumber);
  sub->add_option("--memory-limit", o->memory_limit_gib, "memory limit in GiB (default: 80 % of RAM)")->check(CLI::PositiveNumber);
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  sub->callback([o, &exit_code] {
    const Problem problem = load_problem(o->problem);
    if (!problem.layers_auto)
      throw Error(o->problem + ": mlsr tune needs a [layers_auto] table (count, objective, budget_seconds) in place "
                  "of [[layers]]; this problem lists its layers");
    LayerSearchOptions options;
    options.synthesis.progress = true;
    options.synthesis.threads = o->threads;
    if (o->memory_limit_gib > 0)
      options.synthesis.memory_limit_bytes = static_cast<std::int64_t>(o->memory_limit_gib * (1 << 30));
    const LayerSearchResult r = search_layers(problem, options);
    write_tuned_problem(o->output, r);
    plots::TuningReportFiles files;
    if (!o->report.empty()) files = plots::write_tuning_report(o->report, r, o->problem);

    const auto& w = r.configurations[static_cast<size_t>(r.winner)];
    const nlohmann::json j = to_json(TuneReport{&r, o->output, problem.initial_state, files.markdown});
    if (o->json) {
      std::cout << j.dump(2) << "\n";
    } else {
      std::printf("wrote %s: %zu layer(s), ε = %s, after %zu configurations in %.2f s (budget %.4g s%s)\n",
                  o->output.c_str(), w.epsilon.size(), j["epsilon"].dump().c_str(), r.configurations.size(),
                  r.seconds, r.budget_seconds, r.budget_exhausted ? ", exhausted" : "");
      std::printf("objective (%s): %.6f; mean bound over the cell centres %.6f\n", r.objective_name.c_str(),
                  w.objective, w.mean_bound);
      if (j.contains("bound_at_initial_state"))
        std::printf("lower bound at x0 = %s: %.6f\n", j["initial_state"].dump().c_str(), w.bound_at_initial_state);
      if (!o->report.empty()) std::printf("report: %s\n", files.markdown.c_str());
    }
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
