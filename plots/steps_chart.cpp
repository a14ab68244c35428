#include "plots/steps_chart.hpp"

#include <cstdio>
#include <sstream>

#include "common/core/error.hpp"
#include "verify/steps_statistics.hpp"

namespace mlsr::plots {

namespace {

// "(−5, −5)" for a row of x0, two decimals.
std::string point_text(const Eigen::MatrixXd& x0, Eigen::Index s) {
  std::string out = "(";
  for (Eigen::Index k = 0; k < x0.cols(); ++k) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%s%.2f", k ? ", " : "", x0(s, k));
    out += buffer;
  }
  return out + ")";
}

}  // namespace

std::optional<Figure> steps_chart(const VerificationData& v, const std::string& suffix, int most_states) {
  const auto m = v.x0.rows();
  if (v.steps_quantiles.empty()) return std::nullopt;
  if (static_cast<Eigen::Index>(v.steps_quantiles.size()) != m * steps_quantile_count ||
      static_cast<Eigen::Index>(v.steps_mean.size()) != m)
    throw Error("steps chart: inconsistent measurement sizes");
  std::vector<Eigen::Index> with_runs, shown;
  for (Eigen::Index s = 0; s < m; ++s)
    if (v.steps_quantiles[static_cast<size_t>(s * steps_quantile_count)] >= 0) with_runs.push_back(s);
  if (with_runs.empty()) return std::nullopt;
  const auto c = static_cast<Eigen::Index>(with_runs.size());
  const Eigen::Index k = std::min<Eigen::Index>(most_states, c);
  for (Eigen::Index r = 0; r < k; ++r) {
    const Eigen::Index at = k == 1 ? c / 2 : r * (c - 1) / (k - 1);
    if (shown.empty() || shown.back() != with_runs[static_cast<size_t>(at)]) shown.push_back(with_runs[static_cast<size_t>(at)]);
  }
  Figure f;
  f.name = "steps_to_accept" + suffix;
  f.title = "Steps to acceptance of " + v.problem_name + " (accepted runs)";
  DataTable d;
  d.file = "steps_to_accept" + suffix + ".dat";
  d.notes = {"steps until the DFA accepted, percentiles over the accepted runs of " + std::to_string(v.samples) +
             " per initial state"};
  d.columns = {"fraction"};
  for (Eigen::Index s : shown) d.columns.push_back("steps_state_" + std::to_string(s));
  for (int q = 0; q < steps_quantile_count; ++q) {
    std::vector<double> row{q / 100.0};
    for (Eigen::Index s : shown) row.push_back(v.steps_quantiles[static_cast<size_t>(s * steps_quantile_count + q)]);
    d.rows.push_back(row);
  }
  f.data = {d};
  std::ostringstream script;
  script << "set title " << gnuplot_quote(f.title) << "\n";
  script << "set xlabel 'steps until the specification is satisfied'\nset ylabel 'fraction of accepted runs'\n";
  script << "set yrange [0:1.02]\nset xrange [0:*]\nset key bottom right\nset grid\n";
  script << "plot ";
  for (size_t i = 0; i < shown.size(); ++i) {
    const Eigen::Index s = shown[i];
    char legend[160];
    std::snprintf(legend, sizeof legend, "x0 = %s: mean %.1f, 95%% %d", point_text(v.x0, s).c_str(),
                  v.steps_mean[static_cast<size_t>(s)],
                  v.steps_quantiles[static_cast<size_t>(s * steps_quantile_count + 95)]);
    script << (i ? ", \\\n     " : "") << gnuplot_quote(d.file) << " using " << i + 2
           << ":1 with steps lw 2 lc rgb '" << series_colour(static_cast<int>(i)) << "' title " << gnuplot_quote(legend);
  }
  script << "\n";
  f.script = script.str();
  return f;
}

}  // namespace mlsr::plots
