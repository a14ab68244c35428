// `mlsr plot POLICY.h5 [POLICY2.h5 …] [--verify VERIFY.h5] [--sweep SWEEP.csv|json] -o DIR [--json]`:
// the figures of plots/plot_set.hpp as PNG and SVG, each with its .dat data files
// and its gnuplot script in DIR (docs/figures.md says how to read them).
// Exit 3 when gnuplot is missing (the data files are still written).
#include <cstdio>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/files/policy_table.hpp"
#include "plots/plot_set.hpp"

namespace mlsr::cli {

void add_plot_command(CLI::App& app, int& exit_code) {
  struct Options {
    std::vector<std::string> policies;
    std::string verify, sweep, output;
    bool json = false, no_svg = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand("plot", "Draw the figures (PNG and SVG) of one or more policies");
  sub->add_option("POLICY", o->policies, "policy files (HDF5, from `mlsr synth`); 1-D ones share the bounds chart")
      ->required();
  sub->add_option("--verify", o->verify, "verifier measurements (VERIFY.h5 from `mlsr verify -o`)");
  sub->add_option("--sweep", o->sweep, "ε–δ sweep (CSV or JSON with epsilon and delta)");
  sub->add_option("-o,--output", o->output, "output directory")->required();
  sub->add_flag("--no-svg", o->no_svg, "PNG only");
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  sub->callback([o, &exit_code] {
    std::vector<PolicyTable> tables;
    for (const auto& p : o->policies) tables.push_back(read_policy_file(p));
    plots::PlotInputs in;
    for (const auto& t : tables) in.policies.push_back(&t);
    std::unique_ptr<plots::VerificationData> verification;
    if (!o->verify.empty()) {
      verification = std::make_unique<plots::VerificationData>(plots::read_verification_file(o->verify));
      in.verifications.push_back(verification.get());
    }
    std::vector<plots::SweepRow> sweep;
    if (!o->sweep.empty()) {
      sweep = plots::read_sweep_file(o->sweep);
      in.sweep = &sweep;
    }
    std::vector<std::string> skipped;
    const auto figures = plots::make_figures(in, &skipped);
    plots::RenderOptions options;
    options.svg = !o->no_svg;
    const auto drawn = plots::draw_figures(figures, o->output, options);
    nlohmann::json j;
    j["output"] = o->output;
    j["figures"] = nlohmann::json::array();
    for (const auto& f : drawn)
      j["figures"].push_back({{"name", f.name}, {"title", f.title}, {"png", f.png}, {"svg", f.svg},
                              {"script", f.script}, {"data", f.data}});
    j["skipped"] = skipped;
    if (o->json) {
      std::cout << j.dump(2) << "\n";
    } else {
      for (const auto& f : drawn) std::printf("%s/%s  %s\n", o->output.c_str(), f.png.c_str(), f.title.c_str());
      for (const auto& s : skipped) std::fprintf(stderr, "mlsr plot: skipped %s\n", s.c_str());
    }
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
