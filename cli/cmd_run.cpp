// `mlsr run PROBLEM [PROBLEM2 …] -o DIR [--samples N] [--every K] [--horizon H] [--seed S]
//   [--threads N] [--no-verify] [--no-sweep] [--sweep-points N] [--no-svg] [--json]
//   [--checkpoint DIR [--checkpoint-every S]]`:
// for each problem: synthesis (DIR/<name>.policy.h5) and verification (DIR/<name>.verify.h5);
// then the ε–δ sweep of the model of the problem with the most layers (DIR/sweep.csv), every figure of
// plots/plot_set.hpp over all the policies, and DIR/report.md (plots/run_report.hpp).
// Several problems on one grid (e.g. the car park's variants) share the bounds chart.
// Exit code 2 when a verification found a violated bound or exit rate.

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "synth/report/policy_summary_json.hpp"
#include "synth/report/relation_choice_json.hpp"
#include "cli/checkpoint_signals.hpp"
#include "cli/tuned_synthesis.hpp"
#include "synth/pipeline/dp_checkpoint_file.hpp"
#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/files/text_file.hpp"
#include "plots/plot_set.hpp"
#include "plots/run_report.hpp"
#include "plots/sweep_data.hpp"
#include "plots/verification_data.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"
#include "verify/verify_file.hpp"

namespace mlsr::cli {

namespace {

namespace fs = std::filesystem;

struct RunOptions {
  std::vector<std::string> problems;
  std::string output;
  std::int64_t samples = 0, horizon = 0, seed = -1;
  int every = 1, threads = 0, sweep_points = 15;
  bool no_verify = false, no_sweep = false, no_svg = false, json = false;
  std::string checkpoint;  // checkpoints of problem <name> in checkpoint/<name> (docs/checkpoint.md)
  double checkpoint_every = 300.0;
};

// What the run collects over its problems: the policies, measurements and report records.
struct RunState {
  std::vector<Problem> problems;
  size_t main = 0;  // the problem whose model the ε–δ sweep is of
  std::vector<plots::SweepRow> sweep;
  std::vector<PolicyTable> tables;
  std::vector<std::unique_ptr<plots::VerificationData>> measured;
  std::vector<plots::RunRecord> records;
  nlohmann::json j;
  bool all_pass = true;
};

// The output directory and the problems (their names must differ: they name the files).
std::vector<Problem> load_run_problems(const RunOptions& options) {
  const RunOptions* o = &options;
  std::error_code ec;
  fs::create_directories(o->output, ec);
  if (!fs::is_directory(o->output)) throw Error("mlsr run: cannot create the output directory " + o->output);

  const size_t P = o->problems.size();
  std::vector<Problem> problems;
  for (const auto& path : o->problems) problems.push_back(load_problem(path));
  for (size_t a = 0; a < P; ++a)
    for (size_t b = a + 1; b < P; ++b)
      if (problems[a].name == problems[b].name)
        throw Error("mlsr run: two problems are named '" + problems[a].name + "' (" + o->problems[a] + ", " +
                    o->problems[b] + "); their files would collide");

  return problems;
}

// Problem k: synthesis (DIR/<name>.policy.h5), the sweep if it is the main one, and the
// verification (DIR/<name>.verify.h5); its JSON entry.
nlohmann::json run_problem(RunState& run, size_t k, const RunOptions& options) {
  const RunOptions* o = &options;
  const size_t P = run.problems.size();
  std::vector<Problem>& problems = run.problems;
  std::vector<PolicyTable>& tables = run.tables;
  std::vector<plots::RunRecord>& records = run.records;
  std::vector<std::unique_ptr<plots::VerificationData>>& measured = run.measured;
  bool& all_pass = run.all_pass;
  const Problem& problem = problems[k];
  std::fprintf(stderr, "mlsr run: [%zu/%zu] %s: synthesis\n", k + 1, P, problem.name.c_str());
  SynthesisOptions so;
  so.progress = true;
  if (!o->checkpoint.empty()) so.checkpoint_dir = (fs::path(o->checkpoint) / problem.name).string();
  so.checkpoint_every = o->checkpoint_every;
  so.threads = o->threads;
  // [layers_auto]: the layer search first, its report in DIR/<name>.tuning/.
  const Synthesis s = synthesize_problem(
      problem, so, problem.layers_auto ? (fs::path(o->output) / (problem.name + ".tuning")).string() : "");
  for (const auto& w : s.warnings) std::cerr << "mlsr: warning: " << w << "\n";
  tables[k] = make_policy_table(s);
  if (k == run.main && !o->no_sweep) {
    std::fprintf(stderr, "mlsr run: ε–δ sweep of %s (%d points)\n", problem.name.c_str(), o->sweep_points);
    run.sweep = plots::sweep_rows(tradeoff_sweep(s, o->sweep_points));
  }
  const PolicyTable& t = tables[k];
  plots::RunRecord& r = records[k];
  r.problem_path = o->problems[k];
  r.table = &t;
  r.delta_overridden = s.delta_overridden;
  r.warnings = s.warnings;
  r.synthesis_seconds = s.seconds.total;
  if (s.relation_choice) r.relation_choice = s.relation_choice->reason;
  r.policy_file = problem.name + ".policy.h5";
  write_policy_file((fs::path(o->output) / r.policy_file).string(), t);
  if (!so.checkpoint_dir.empty()) remove_checkpoint(so.checkpoint_dir);
  nlohmann::json pj;
  pj["name"] = problem.name;
  pj["problem"] = o->problems[k];
  pj["policy"] = r.policy_file;
  pj["synthesis_seconds"] = s.seconds.total;
  pj["converged"] = s.dp.converged;
  pj["delta"] = to_json(s.delta);
  if (s.relation_choice) pj["relation_choice"] = relation_choice_json(*s.relation_choice);
  add_policy_summary(pj, t, summarize_policy(t));
  if (!o->no_verify) {
    std::fprintf(stderr, "mlsr run: [%zu/%zu] %s: verification\n", k + 1, P, problem.name.c_str());
    VerifyOptions vo = default_verify_options(t);
    if (o->samples > 0) vo.samples = o->samples;
    if (o->horizon > 0) vo.horizon = o->horizon;
    if (o->seed >= 0) vo.seed = static_cast<std::uint64_t>(o->seed);
    vo.every = o->every;
    vo.threads = o->threads;
    vo.progress = true;
    const VerifyResult vr = verify_policy(t, vo);
    r.verify_file = problem.name + ".verify.h5";
    write_verify_file((fs::path(o->output) / r.verify_file).string(), t, vr);
    measured[k] = std::make_unique<plots::VerificationData>(plots::verification_data(t, vr));
    r.verification = measured[k].get();
    all_pass = all_pass && vr.pass;
    pj["verify"] = r.verify_file;
    pj["verification_pass"] = vr.pass;
    pj["verification_seconds"] = vr.seconds;
  }
  return pj;
}

// The sweep's CSV, every figure and DIR/report.md; returns the report's path.
std::string draw_and_report(RunState& run, const RunOptions& options, std::vector<plots::RenderedFigure>& drawn) {
  const RunOptions* o = &options;
  std::vector<Problem>& problems = run.problems;
  std::vector<PolicyTable>& tables = run.tables;
  const size_t main = run.main;
  std::vector<plots::SweepRow>& sweep = run.sweep;
  std::vector<std::string> notes;
  plots::PlotInputs in;
  for (const auto& t : tables) in.policies.push_back(&t);
  for (const auto& m : run.measured)
    if (m) in.verifications.push_back(m.get());
  if (!o->no_sweep) {
    plots::write_sweep_csv((fs::path(o->output) / "sweep.csv").string(), sweep);
    in.sweep = &sweep;
    notes.push_back(std::string("ε–δ sweep (sweep.csv) of ") + problems[main].name + "'s model, " +
                    (problems[main].D ? "with the problem's fixed D" : "with D computed per ε") +
                    ", deviation set of its " + tables[main].abstraction_method + " abstraction.");
  }
  std::vector<std::string> skipped;
  const auto figures = plots::make_figures(in, &skipped);
  plots::RenderOptions ro;
  ro.svg = !o->no_svg;
  std::fprintf(stderr, "mlsr run: drawing %zu figures\n", figures.size());
  drawn = plots::draw_figures(figures, o->output, ro);
  for (const auto& s : skipped) notes.push_back("not drawn: " + s);

  const std::string report = (fs::path(o->output) / "report.md").string();
  write_text_file(report, plots::run_report(run.records, drawn, notes));
  return report;
}

// The whole run; 2 when a verification found a violated guarantee, else 0.
int run_all(const RunOptions& options) {
  const RunOptions* o = &options;
  if (!plots::gnuplot_available())
    throw Error("mlsr run: gnuplot not found (install gnuplot-nox, or set MLSR_GNUPLOT); nothing was run",
                ErrorKind::internal);
  RunState run;
  run.problems = load_run_problems(options);
  const size_t P = run.problems.size();
  // The sweep is of the problem with the most layers (the last such): its layers are marked on it.
  for (size_t k = 0; k < P; ++k)
    if (run.problems[k].num_layers() >= run.problems[run.main].num_layers()) run.main = k;
  run.tables.resize(P);
  run.measured.resize(P);
  run.records.resize(P);
  nlohmann::json& j = run.j;
  j["output"] = o->output;
  j["problems"] = nlohmann::json::array();
  {
    const CheckpointSignals signals(o->checkpoint);
    try {
      for (size_t k = 0; k < P; ++k) j["problems"].push_back(run_problem(run, k, options));
    } catch (const Error& e) {
      signals.explain(e);
      throw;
    }
    std::error_code ec;
    if (!o->checkpoint.empty() && fs::is_empty(o->checkpoint, ec)) fs::remove(o->checkpoint, ec);
  }

  std::vector<plots::RenderedFigure> drawn;
  const std::string report = draw_and_report(run, options, drawn);
  const bool all_pass = run.all_pass;
  const std::vector<plots::RunRecord>& records = run.records;
  j["report"] = "report.md";
  j["verification_pass"] = o->no_verify ? nlohmann::json(nullptr) : nlohmann::json(all_pass);
  j["figures"] = nlohmann::json::array();
  for (const auto& f : drawn) j["figures"].push_back(f.png);
  if (o->json) {
    std::cout << j.dump(2) << "\n";
  } else {
    for (const auto& r : records)
      std::printf("%s: verification %s\n", r.table->problem_name.c_str(), plots::verification_verdict(r).c_str());
    std::printf("wrote %s (%zu figures)\n", report.c_str(), drawn.size());
  }
  if (!all_pass) std::cerr << "mlsr run: a verified guarantee was violated (see " << report << ")\n";
  return all_pass ? 0 : 2;
}

}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<RunOptions>();
  auto* sub = app.add_subcommand("run", "Synthesis, verification, figures and a report, into one directory");
  sub->add_option("PROBLEM", o->problems, "problem files (TOML); 1-D ones share the bounds chart, in this order")->required();
  sub->add_option("-o,--output", o->output, "output directory")->required();
  sub->add_option("--samples", o->samples, "verification runs per initial state (default: the problem's)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--horizon", o->horizon, "verification horizon (default: the problem's)")->check(CLI::PositiveNumber);
  sub->add_option("--seed", o->seed, "verification seed (default: the problem's)")->check(CLI::NonNegativeNumber);
  sub->add_option("--every", o->every, "verify every K-th cell centre (default 1)")->check(CLI::PositiveNumber);
  sub->add_option("--threads", o->threads, "OpenMP threads (default: all cores)")->check(CLI::NonNegativeNumber);
  sub->add_option("--sweep-points", o->sweep_points, "points of the ε–δ sweep (default 15)")->check(CLI::Range(2, 200));
  sub->add_flag("--no-verify", o->no_verify, "skip the verification");
  sub->add_flag("--no-sweep", o->no_sweep, "skip the ε–δ sweep and its figure");
  sub->add_flag("--no-svg", o->no_svg, "PNG figures only");
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  add_checkpoint_options(sub, o->checkpoint, o->checkpoint_every);  // problem <name>'s in DIR/<name>
  sub->callback([o, &exit_code] { exit_code = run_all(*o); });
}

}  // namespace mlsr::cli
