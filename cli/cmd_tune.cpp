// `mlsr tune IN.toml -o OUT.toml [--budget SECONDS] [--report DIR] [--threads N] [--memory-limit GIB] [--json]`:
// on any problem file, the outer search of shape × interface × mode × the layer search
// (synth/search/variant_search.hpp, SPEC §13, docs/tuning.md); writes the
// winner as a plain problem file (explicit [[layers]], covers, similarity.D or a box's w,
// abstraction.method) atomically, so that `mlsr synth OUT.toml` reproduces the
// bound without the search. The written file is read back and checked first.

#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/core/error.hpp"
#include "plots/tuning_report.hpp"
#include "synth/report/tune_report.hpp"
#include "synth/search/tuned_problem_file.hpp"
#include "synth/search/layer_search.hpp"
#include "synth/search/variant_search.hpp"

namespace mlsr::cli {
namespace {

// --budget: seconds > 0, finite; anything else is refused naming the value.
double parse_budget(const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v) || !(v > 0.0))
    throw Error("--budget '" + text + "': expected the search's wall-clock budget in seconds, a number > 0 (e.g. --budget 300)");
  return v;
}

void print_variants(const VariantSearchResult& r) {
  for (size_t i = 0; i < r.variants.size(); ++i) {
    const TriedVariant& v = r.variants[i];
    std::printf("  variant %zu: %s, feedback %s%s, method %s: %s", i, v.shape.c_str(), v.feedback.c_str(),
                v.margin > 0 ? (" (margin " + std::to_string(v.margin) + ")").c_str() : "",
                v.method.empty() ? "as in the file" : v.method.c_str(), v.status.c_str());
    if (v.status == "winner" || v.status == "evaluated") std::printf(", objective %.6f", v.objective);
    if (v.order >= 0) std::printf(", run %d", v.order + 1);
    std::printf(" (score %.3g, %.2f s, %lld sweeps, %zu configurations, %d stopped early)%s%s\n", v.score, v.seconds,
                static_cast<long long>(v.sweeps), v.configurations, v.stopped_early, v.reason.empty() ? "" : ": ",
                v.reason.c_str());
  }
}

}  // namespace

void add_tune_command(CLI::App& app, int& exit_code) {
  struct Options {
    std::string problem, output, report, budget;
    int threads = 0;
    double memory_limit_gib = 0;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand("tune", "Choose the relation, interface, mode and layers of a problem and write them as a plain problem file");
  sub->add_option("PROBLEM", o->problem, "problem file (TOML), with [[layers]] or [layers_auto]")->required();
  sub->add_option("--budget", o->budget, "wall-clock budget in seconds (default: layers_auto.budget_seconds)");
  sub->add_option("-o,--output", o->output, "problem file to write, with explicit [[layers]] (TOML)")->required();
  sub->add_option("--report", o->report, "directory for the search report (tuning.md, tuning.json, figure)");
  sub->add_option("--threads", o->threads, "OpenMP threads (default: all cores)")->check(CLI::NonNegativeNumber);
  sub->add_option("--memory-limit", o->memory_limit_gib, "memory limit in GiB (default: 80 % of RAM)")->check(CLI::PositiveNumber);
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  sub->callback([o, &exit_code] {
    const double budget = o->budget.empty() ? 0.0 : parse_budget(o->budget);
    const Problem problem = load_problem(o->problem);
    if (!problem.layers_auto && o->budget.empty())
      throw Error(o->problem + ": mlsr tune on a problem without [layers_auto] needs --budget SECONDS (the search's "
                  "wall-clock budget)");
    VariantSearchOptions options;
    options.budget_seconds = budget;
    options.layers.synthesis.progress = true;
    options.layers.synthesis.threads = o->threads;
    if (o->memory_limit_gib > 0)
      options.layers.synthesis.memory_limit_bytes = static_cast<std::int64_t>(o->memory_limit_gib * (1 << 30));
    const VariantSearchResult vr = search_variants(problem, options);
    const LayerSearchResult& r = vr.best;
    write_tuned_problem(o->output, r);
    plots::TuningReportFiles files;
    if (!o->report.empty()) files = plots::write_tuning_report(o->report, r, o->problem);

    const auto& w = r.configurations[static_cast<size_t>(r.winner)];
    TuneReport report{&r, o->output, problem.initial_state, files.markdown};
    report.variants = &vr;
    report.layers_requested = requested_layer_count(problem);
    const nlohmann::json j = to_json(report);
    // A fixed count is the most the search adds: when the budget ends first, the file holds
    // fewer layers (each stage keeps the previous set, SPEC §13). Say so, not silently.
    const auto requested = static_cast<size_t>(report.layers_requested);
    if (requested > 0 && w.epsilon.size() < requested)
      std::fprintf(stderr, "mlsr tune: note: %zu of the %zu requested layers within the budget of %.4g s; a larger "
                   "--budget lets the search add the others\n", w.epsilon.size(), requested, vr.budget_seconds);
    if (o->json) {
      std::cout << j.dump(2) << "\n";
    } else {
      print_variants(vr);
      std::printf("wrote %s: %s, %zu layer(s), ε = %s, after %zu variants in %.2f s (budget %.4g s), %lld DP sweeps\n",
                  o->output.c_str(), j["shape"].get<std::string>().c_str(), w.epsilon.size(), j["epsilon"].dump().c_str(),
                  vr.variants.size(), vr.seconds, vr.budget_seconds, static_cast<long long>(vr.total_sweeps));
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
