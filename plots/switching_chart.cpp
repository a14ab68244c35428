#include "plots/switching_chart.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <sstream>

#include "common/core/error.hpp"
#include "plots/policy_view.hpp"

namespace mlsr::plots {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

std::string file_of(const PolicyTable& t) { return "switching_" + t.problem_name + ".dat"; }

std::string pale_colour(const std::string& hex) {  // 75 % towards white
  const long v = std::stol(hex.substr(1), nullptr, 16);
  long out = 0;
  for (int shift = 16; shift >= 0; shift -= 8) {
    const long c = (v >> shift) & 0xff;
    out |= ((c + 3 * 255) / 4) << shift;
  }
  char b[16];
  std::snprintf(b, sizeof b, "%06lx", out);
  return b;
}

std::string layer_colours(int L) {
  std::ostringstream s;
  s << "lcol(j) = ";
  for (int j = 1; j <= L; ++j) s << "j == " << j << " ? 0x" << series_colour(j - 1).substr(1) << " : ";
  s << "0xffffff\npcol(j) = ";
  for (int j = 1; j <= L; ++j) s << "j == " << j << " ? 0x" << pale_colour(series_colour(j - 1)) << " : ";
  s << "0xffffff\n";
  return s.str();
}

}  // namespace

std::vector<DataTable> switching_chart_data(const PolicyTable& t) {
  const int n = t.state_dim();
  if (n != 1 && n != 2)
    throw Error("switching chart: '" + t.problem_name + "' has a " + std::to_string(n) +
                "-D state space; only 1-D and 2-D are drawn");
  const int q = main_state(t);
  const int L = t.num_layers();
  DataTable d;
  d.file = file_of(t);
  d.notes = {"switching strategy of " + policy_label(t),
             "DFA state q = " + std::to_string(q) + " (0-based; the state runs start in); layers 1-based, 0 = none"};
  if (n == 1) d.columns = {"x"};
  else d.columns = {"x1", "x2"};
  d.columns.push_back("start_layer");
  for (int i = 1; i <= L; ++i) {
    d.columns.push_back("next_from_" + std::to_string(i));
    d.columns.push_back("input_from_" + std::to_string(i));
    d.columns.push_back("value_from_" + std::to_string(i));
  }
  const std::int64_t block = n == 2 ? t.cells[1] : t.num_cells() + 1;
  for (std::int64_t c = 0; c < t.num_cells(); ++c) {
    if (n == 2 && c > 0 && c % block == 0) d.rows.emplace_back();
    const auto s = static_cast<size_t>(c);
    if (n == 1 && !t.inside[s]) continue;
    std::vector<double> row;
    const Eigen::VectorXd x = state_center(t, c);
    for (int k = 0; k < n; ++k) row.push_back(x(k));
    const bool start_active = t.initial_dfa_state[s] >= 0 && t.dfa.is_active(t.initial_dfa_state[s]);
    row.push_back(t.inside[s] && start_active ? t.initial_layer[s] + 1 : 0);
    for (int i = 0; i < L; ++i) {
      if (q < 0 || !t.inside[s] || !t.present(i, c, q)) {
        row.push_back(0);
        row.push_back(nan);
        row.push_back(nan);
        continue;
      }
      const auto k = static_cast<size_t>(t.index(i, q, c));
      const int j = t.next_layer[k], u = t.input[k];
      row.push_back(j >= 0 ? j + 1 : 0);
      row.push_back(u >= 0 ? t.inputs(u, 0) : nan);
      row.push_back(t.value[k]);
    }
    d.rows.push_back(row);
  }
  return {d};
}

std::string switching_chart_script(const PolicyTable& t) {
  const int n = t.state_dim();
  const int L = t.num_layers();
  const std::string file = gnuplot_quote(file_of(t));
  std::ostringstream s;
  s << layer_colours(L);
  const auto shapes = region_shapes(t);
  if (n == 1) {
    const double half = t.widths(0) * 0.6;  // slight overlap: no seams between cells
    s << "set multiplot layout 2,1 title " << gnuplot_quote("Switching strategy of " + policy_label(t) +
                                                        "\ncolour = layer: the start layer at x0 = x̂, and the target j "
                                                        "of the switch s_ij in each layer i (pale: value 0)")
      << "\n";
    s << "set lmargin 14\nset rmargin 4\nset tmargin 4\n";
    s << "set xrange [" << t.state_lower(0) << ":" << t.state_upper(0) << "]\n";
    s << "set yrange [-0.6:" << L + 1.0 << "]\n";
    s << "set ytics (" << gnuplot_quote("start at x0") << " 0";
    for (int i = 1; i <= L; ++i) s << ", " << gnuplot_quote("in layer " + std::to_string(i)) << " " << i;
    s << ")\nset grid noytics\nset key at graph 0.5, graph 1.02 center bottom horizontal noopaque nobox\n";
    for (size_t k = 0; k < shapes.size(); ++k) {
      const double lo = shapes[k].corners[0](0), hi = shapes[k].corners[1](0);
      const char* colour = k == 0 ? "#2ca02c" : k == 1 ? "#d62728" : "#9467bd";
      s << "set object " << k + 1 << " rect from " << lo << ", graph 0 to " << hi
        << ", graph 1 behind fc rgb '" << colour << "' fs transparent solid 0.12 noborder\n";
      s << "set label " << k + 1 << " " << gnuplot_quote(shapes[k].name) << " at " << (lo + hi) / 2 << ", "
        << L + 0.7 << " center front tc rgb '" << colour << "'\n";
    }
    s << "plot ";
    for (int row = 0; row <= L; ++row) {
      const int col = row == 0 ? 2 : 3 * row;
      for (int pale = 0; pale < (row == 0 ? 1 : 2); ++pale) {
        std::ostringstream c;
        c << "$" << col << " > 0";
        if (row > 0) c << " && $" << col + 2 << (pale ? " <= 0" : " > 0");
        const std::string cond = c.str();
        s << (row || pale ? ", \\\n     " : "") << file << " using 1:(" << cond << " ? " << row << " : NaN):(" << half
          << "):(0.38):(" << (pale ? "pcol" : "lcol") << "($" << col
          << ")) with boxxyerror fs solid 1.0 noborder lc rgb variable notitle";
      }
    }
    for (int j = 1; j <= L; ++j)
      s << ", \\\n     NaN with boxes fs solid 1.0 lc rgb '" << series_colour(j - 1) << "' title "
        << gnuplot_quote("layer " + std::to_string(j) + " (ε = " + format_number(t.epsilon(j - 1)) + ")");
    s << "\n";
    s << "unset object\nunset label\nset tmargin 3\nset key inside top right opaque box\n";
    s << "set title 'abstract input û applied in each layer'\nset xlabel 'x̂ (cell centre)'\n";
    s << "set ytics auto\nset grid ytics\nset ylabel 'û'\n";
    s << "set yrange [" << t.inputs.col(0).minCoeff() - 0.1 << ":" << t.inputs.col(0).maxCoeff() + 0.1 << "]\n";
    s << "plot ";
    for (int i = 1; i <= L; ++i)
      s << (i > 1 ? ", " : "") << file << " using 1:" << 3 * i + 1 << " with steps lw 1.6 lc rgb '"
        << series_colour(i - 1) << "' title " << gnuplot_quote("in layer " + std::to_string(i));
    s << "\nunset multiplot\n";
    return s.str();
  }
  // 2-D: one image per row of the 1-D chart.
  const int panels = L + 1;
  const int cols = panels <= 2 ? panels : 2, rows = (panels + cols - 1) / cols;
  s << "set multiplot layout " << rows << "," << cols << " title "
    << gnuplot_quote("Switching strategy of " + policy_label(t) +
                     " (colour = layer; white: layer absent, value 0, or already decided)")
    << "\n";
  s << "set size ratio -1\nset xrange [" << t.state_lower(0) << ":" << t.state_upper(0) << "]\n";
  s << "set yrange [" << t.state_lower(1) << ":" << t.state_upper(1) << "]\n";
  s << "set xlabel 'x1'\nset ylabel 'x2'\nunset colorbox\nunset key\nset cbrange [0:" << L << "]\n";
  s << "set palette defined (0 '#ffffff'";
  for (int j = 1; j <= L; ++j) s << ", " << j << " '" << series_colour(j - 1) << "'";
  s << ")\nset palette maxcolors " << L + 1 << "\nset grid front\n";
  for (size_t k = 0; k < shapes.size(); ++k) {
    s << "set object " << k + 1 << " polygon from ";
    for (size_t v = 0; v <= shapes[k].corners.size(); ++v) {
      const auto& p = shapes[k].corners[v % shapes[k].corners.size()];
      s << (v ? " to " : "") << p(0) << "," << p(1);
    }
    s << " front fs empty border lc rgb '#000000' lw 1.5\n";
    const Eigen::VectorXd mid = (shapes[k].corners[0] + shapes[k].corners[2]) / 2;
    s << "set label " << k + 1 << " " << gnuplot_quote(shapes[k].name) << " at " << mid(0) << "," << mid(1)
      << " center front\n";
  }
  const char* image = axis_aligned(t) ? "with image" : "with points pt 5 ps 0.5 palette";
  for (int row = 0; row <= L; ++row) {
    const int col = row == 0 ? 3 : 3 * row + 1;
    s << "set title " << gnuplot_quote(row == 0 ? std::string("start layer at x0 = x̂")
                                                : "switch target s_" + std::to_string(row) + "j in layer " +
                                                      std::to_string(row))
      << "\n";
    if (row == 0)
      s << "plot " << file << " using 1:2:($" << col << " > 0 ? $" << col << " : NaN) " << image << " notitle\n";
    else
      s << "plot " << file << " using 1:2:($" << col << " > 0 && $" << col + 2 << " > 0 ? $" << col << " : NaN) "
        << image << " notitle\n";
  }
  s << "unset multiplot\n";
  return s.str();
}

Figure switching_chart(const PolicyTable& table) {
  Figure f;
  f.name = "switching_" + table.problem_name;
  f.title = "Switching strategy of " + table.problem_name + " (paper Fig. 1)";
  f.data = switching_chart_data(table);
  f.script = switching_chart_script(table);
  if (table.state_dim() == 2) f.width = 960, f.height = table.num_layers() + 1 <= 2 ? 520 : 960;
  else f.height = 640;
  return f;
}

}  // namespace mlsr::plots
