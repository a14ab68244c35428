#include "plots/tuning_report.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "common/core/error.hpp"
#include "common/files/json_values.hpp"
#include "common/files/text_file.hpp"
#include "plots/gnuplot_driver.hpp"
#include "plots/tuning_chart.hpp"

namespace mlsr::plots {
namespace {

std::string number(double v, int digits = 6) {
  if (std::isnan(v)) return "–";
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

std::string box_text(const std::optional<Box>& b) {
  if (!b) return "all";
  std::ostringstream s;
  for (Eigen::Index d = 0; d < b->lower.size(); ++d)
    s << (d ? " × " : "") << "[" << number(b->lower(d), 4) << ", " << number(b->upper(d), 4) << "]";
  return s.str();
}

void write_text(const std::string& path, const std::string& text) { write_text_file(path, text); }

}  // namespace

nlohmann::json tuning_json(const LayerSearchResult& s) {
  nlohmann::json j;
  j["objective"] = s.objective_name;
  j["winner"] = s.winner;
  j["seconds"] = s.seconds;
  j["budget_seconds"] = s.budget_seconds;
  j["budget_exhausted"] = s.budget_exhausted;
  j["epsilon_range"] = {s.epsilon_low, s.epsilon_high};
  j["D"] = to_json(s.D);
  j["D_computed"] = s.D_computed;
  if (s.box.size() > 0) j["box"] = std::vector<double>(s.box.data(), s.box.data() + s.box.size());  // a box relation
  j["sweep"] = nlohmann::json::array();
  for (const auto& p : s.sweep) j["sweep"].push_back({{"epsilon", p.epsilon}, {"delta", p.delta}, {"feasible", p.feasible}});
  j["configurations"] = nlohmann::json::array();
  for (const auto& c : s.configurations) {
    nlohmann::json e;
    e["index"] = c.index;
    e["stage"] = c.stage;
    e["epsilon"] = c.epsilon;
    e["cover"] = nlohmann::json::array();
    for (const auto& b : c.cover)
      e["cover"].push_back(b ? nlohmann::json{{"lower", to_json(b->lower)}, {"upper", to_json(b->upper)}}
                             : nlohmann::json(nullptr));
    e["delta"] = to_json(c.delta);
    e["evaluated"] = c.evaluated;
    e["ranking"] = c.ranking;
    e["max_iterations"] = c.max_iterations;
    e["iterations"] = c.iterations;
    e["converged"] = c.converged;
    e["capped"] = c.capped;
    e["reused"] = c.reused >= 0 ? nlohmann::json(c.reused) : nlohmann::json(nullptr);
    e["objective"] = c.objective;
    e["bound_at_initial_state"] = std::isnan(c.bound_at_initial_state) ? nlohmann::json(nullptr)
                                                                        : nlohmann::json(c.bound_at_initial_state);
    e["mean_bound"] = c.mean_bound;
    e["seconds"] = c.seconds;
    e["failure"] = c.failure;
    j["configurations"].push_back(e);
  }
  return j;
}

std::string tuning_markdown(const LayerSearchResult& s, const std::string& problem_path, const std::string& png) {
  std::ostringstream m;
  m << "# Layer search: " << problem_path << "\n\n";
  if (s.winner >= 0) {
    const auto& w = s.configurations[static_cast<size_t>(s.winner)];
    m << "Winner (configuration " << s.winner
      << (w.reused >= 0 ? ", the DP of configuration " + std::to_string(w.reused) + ", which ran with the full settings"
                        : std::string(", re-synthesised with the full settings"))
      << (w.capped && !w.converged ? " and a sweep cap of " + std::to_string(w.max_iterations) + " from the budget" : std::string())
      << "): ε = (";
    for (size_t i = 0; i < w.epsilon.size(); ++i) m << (i ? ", " : "") << number(w.epsilon[i]);
    m << "), objective (" << s.objective_name << ") **" << number(w.objective) << "**";
    if (!std::isnan(w.bound_at_initial_state)) m << ", bound at the initial state " << number(w.bound_at_initial_state);
    m << ", mean bound " << number(w.mean_bound) << ".\n\n";
  }
  m << s.configurations.size() << " configurations in " << number(s.seconds, 4) << " s (budget "
    << number(s.budget_seconds, 4) << " s" << (s.budget_exhausted ? ", exhausted" : "") << "); ε range tried ["
    << number(s.epsilon_low) << ", " << number(s.epsilon_high) << "]; "
    << (s.box.size() > 0 ? std::string("box w ") + (s.box_computed ? "computed once" : "given or recomputed")
                         : std::string("D ") + (s.D_computed ? "computed once" : "given"))
    << ". Every bound below is the bound of that configuration's own DP (ranking rows: with the sweep limit shown, "
       "a valid but lower bound).\n\n";
  if (!png.empty()) m << "![bound per configuration](" << png << ")\n\n";
  else m << "(figure not drawn: gnuplot not found)\n\n";
  m << "| # | stage | ε | covers | δ (rows = from) | bound x0 | mean | sweeps | s | note |\n";
  m << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : s.configurations) {
    m << "| " << c.index << (c.index == s.winner ? " **winner**" : "") << " | " << c.stage << " | ";
    for (size_t i = 0; i < c.epsilon.size(); ++i) m << (i ? ", " : "") << number(c.epsilon[i]);
    m << " | ";
    for (size_t i = 0; i < c.cover.size(); ++i) m << (i ? "; " : "") << box_text(c.cover[i]);
    m << " | ";
    for (Eigen::Index i = 0; i < c.delta.rows(); ++i) {
      m << (i ? "; " : "");
      for (Eigen::Index j = 0; j < c.delta.cols(); ++j) m << (j ? " " : "") << number(c.delta(i, j), 3);
    }
    m << " | " << (c.evaluated ? number(c.bound_at_initial_state) : "–") << " | "
      << (c.evaluated ? number(c.mean_bound) : "–") << " | "
      << (c.evaluated ? std::to_string(c.iterations) + (c.ranking ? " (≤ " + std::to_string(c.max_iterations) + ", ranking)" : "") : "–")
      << " | " << number(c.seconds, 3) << " | " << c.failure
      << (c.reused >= 0 ? (c.failure.empty() ? "" : "; ") + std::string("the DP of configuration ") + std::to_string(c.reused) +
                              " (same settings; the budget was spent, so no re-run and no gap)"
                        : "")
      << " |\n";
  }
  return m.str();
}

TuningReportFiles write_tuning_report(const std::string& dir, const LayerSearchResult& s,
                                      const std::string& problem_path, bool svg) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw Error("cannot create the report directory " + dir);
  TuningReportFiles files;
  if (gnuplot_available()) {
    RenderOptions ro;
    ro.svg = svg;
    files.png = render_figure(tuning_chart(s), dir, ro).png;
  } else {
    write_figure_data(tuning_chart(s), dir);
  }
  files.markdown = (fs::path(dir) / "tuning.md").string();
  files.json = (fs::path(dir) / "tuning.json").string();
  write_text(files.markdown, tuning_markdown(s, problem_path, files.png));
  write_text(files.json, tuning_json(s).dump(2) + "\n");
  if (!files.png.empty()) files.png = (fs::path(dir) / files.png).string();
  return files;
}

}  // namespace mlsr::plots
