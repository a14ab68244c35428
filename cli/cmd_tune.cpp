// `mlsr tune IN.toml -o OUT.toml [--report DIR] [--threads N] [--memory-limit GIB] [--json]`:
// the layer search of a [layers_auto] problem (SPEC §13, docs/tuning.md); writes the
// winner as a plain problem file (explicit [[layers]], covers, similarity.D or a box's w,
// abstraction.method) atomically, so that `mlsr synth OUT.toml` reproduces the
// bound without the search. The written file is read back and checked first.
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/json_util.hpp"
#include "common/core/error.hpp"
#include "common/files/hdf5_io.hpp"
#include "plots/tuning_report.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr::cli {
namespace {

bool same_box(const std::optional<Box>& a, const std::optional<Box>& b) {
  if (a.has_value() != b.has_value()) return false;
  return !a || (a->lower == b->lower && a->upper == b->upper);
}

// The written text must read back as exactly the winner (a formatting slip would
// silently change the bound `mlsr synth` reproduces).
void check_round_trip(const std::string& text, const std::string& path, const LayerSearchResult& r) {
  const Problem back = parse_problem(text, path);
  // The relation: D for an ellipsoid; for a box no D, and the computed w when it was written.
  const bool relation = back.similarity_shape == r.problem.similarity_shape &&
                        back.interface.feedback == r.problem.interface.feedback &&
                        (back.similarity_shape == RelationShape::box
                             ? !back.D && (!r.box_computed || (back.similarity_box && *back.similarity_box == r.box))
                             : back.D && *back.D == r.D);
  bool same = back.layers.size() == r.problem.layers.size() && relation &&
              back.abstraction_method == r.problem.abstraction_method && !back.layers_auto &&
              back.max_iterations == r.problem.max_iterations;
  for (size_t i = 0; same && i < back.layers.size(); ++i)
    same = back.layers[i].epsilon == r.problem.layers[i].epsilon && same_box(back.layers[i].cover, r.problem.layers[i].cover);
  if (!same) throw Error("mlsr tune: the written problem does not read back as the chosen layers", ErrorKind::internal);
}

}  // namespace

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
    if (o->threads > 0) omp_set_num_threads(o->threads);
    const Problem problem = load_problem(o->problem);
    if (!problem.layers_auto)
      throw Error(o->problem + ": mlsr tune needs a [layers_auto] table (count, objective, budget_seconds) in place "
                  "of [[layers]]; this problem lists its layers");
    LayerSearchOptions options;
    options.synthesis.progress = true;
    if (o->memory_limit_gib > 0)
      options.synthesis.memory_limit_bytes = static_cast<std::int64_t>(o->memory_limit_gib * (1 << 30));
    const LayerSearchResult r = search_layers(problem, options);
    const std::string& text = r.problem.source_text;
    check_round_trip(text, o->output, r);
    {
      AtomicFile file(o->output);
      std::ofstream f(file.path(), std::ios::binary);
      if (!f) throw Error("cannot write " + o->output);
      f << text;
      f.close();
      if (!f) throw Error("cannot write " + o->output);
      file.commit();
    }
    plots::TuningReportFiles files;
    if (!o->report.empty()) files = plots::write_tuning_report(o->report, r, o->problem);

    const auto& w = r.configurations[static_cast<size_t>(r.winner)];
    nlohmann::json j;
    j["output"] = o->output;
    j["objective"] = r.objective_name;
    j["objective_value"] = w.objective;
    j["epsilon"] = w.epsilon;
    j["delta"] = to_json(w.delta);
    j["D"] = to_json(r.D);  // empty for a box relation
    j["shape"] = r.problem.similarity_shape == RelationShape::box ? "box" : "ellipsoid";
    if (r.box.size() > 0) j["box"] = std::vector<double>(r.box.data(), r.box.data() + r.box.size());
    j["num_layers"] = w.epsilon.size();
    j["configurations"] = r.configurations.size();
    j["seconds"] = r.seconds;
    j["budget_seconds"] = r.budget_seconds;
    j["budget_exhausted"] = r.budget_exhausted;
    j["mean_bound"] = w.mean_bound;
    if (!std::isnan(w.bound_at_initial_state)) {
      j["initial_state"] = to_json(*problem.initial_state);
      j["bound_at_initial_state"] = w.bound_at_initial_state;
    }
    if (!o->report.empty()) j["report"] = files.markdown;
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
