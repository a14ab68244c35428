#include "plots/heatmap_chart.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/core/error.hpp"
#include "plots/policy_view.hpp"

namespace mlsr::plots {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

void check(const PolicyTable& t, const char* what) {
  if (t.state_dim() != 2)
    throw Error(std::string(what) + ": '" + t.problem_name + "' has a " + std::to_string(t.state_dim()) +
                "-D state space; heat maps need 2-D");
}

std::string axes(const PolicyTable& t) {
  std::ostringstream s;
  s << "set size ratio -1\nset xrange [" << t.state_lower(0) << ":" << t.state_upper(0) << "]\n"
    << "set yrange [" << t.state_lower(1) << ":" << t.state_upper(1) << "]\n"
    << "set xlabel 'x1'\nset ylabel 'x2'\nunset grid\n";
  return s.str();
}

std::string region_labels(const PolicyTable& t) {
  std::ostringstream s;
  const auto shapes = region_shapes(t);
  for (size_t k = 0; k < shapes.size(); ++k) {
    const Eigen::VectorXd mid = (shapes[k].corners[0] + shapes[k].corners[2]) / 2;
    s << "set label " << k + 1 << " " << gnuplot_quote(shapes[k].name) << " at " << mid(0) << "," << mid(1)
      << " center front tc rgb '#000000' font ',13'\n";
  }
  return s.str();
}

DataTable regions_table(const PolicyTable& t, const std::string& file) {
  DataTable r;
  r.file = file;
  r.notes = {"regions (atoms) of the specification, pre-images in the state space, closed polygons"};
  r.columns = {"region", "x1", "x2"};
  const auto shapes = region_shapes(t);
  for (size_t k = 0; k < shapes.size(); ++k) {
    if (k) r.rows.emplace_back();
    for (size_t v = 0; v <= shapes[k].corners.size(); ++v) {
      const auto& p = shapes[k].corners[v % shapes[k].corners.size()];
      r.rows.push_back({static_cast<double>(k + 1), p(0), p(1)});
    }
  }
  return r;
}

std::string image_style(const PolicyTable& t) {
  return axis_aligned(t) ? "with image" : "with points pt 5 ps 0.6 palette";
}

}  // namespace

std::vector<DataTable> bound_map_data(const PolicyTable& t, const VerificationData* v) {
  check(t, "bound map");
  const std::string stem = "bound_map_" + t.problem_name;
  DataTable d;
  d.file = stem + ".dat";
  d.notes = {"guaranteed lower bound on P(" + t.dfa.formula + ") from x0 = cell centre, " + policy_label(t)};
  d.columns = {"x1", "x2", "lower_bound"};
  const std::int64_t block = t.cells[1];
  for (std::int64_t c = 0; c < t.num_cells(); ++c) {
    if (c > 0 && c % block == 0) d.rows.emplace_back();
    const Eigen::VectorXd x = state_center(t, c);
    const auto s = static_cast<size_t>(c);
    d.rows.push_back({x(0), x(1), t.inside[s] ? t.initial_lower_bound[s] : nan});
  }
  std::vector<DataTable> out = {d, regions_table(t, stem + "_regions.dat")};
  if (v && !v->trajectories.empty()) {
    DataTable tr;
    tr.file = stem + "_trajectories.dat";
    tr.notes = {"recorded runs of the verifier (real state x, abstract state x_hat, active layer)"};
    tr.columns = {"trajectory", "t", "x1", "x2", "xhat1", "xhat2", "layer"};
    for (size_t k = 0; k < v->trajectories.size(); ++k) {
      const TrajectoryPath& p = v->trajectories[k];
      if (p.x.cols() < 2) continue;
      if (!tr.rows.empty()) tr.rows.emplace_back();
      for (Eigen::Index s = 0; s < p.x.rows(); ++s)
        tr.rows.push_back({static_cast<double>(k + 1), static_cast<double>(s), p.x(s, 0), p.x(s, 1), p.x_hat(s, 0),
                           p.x_hat(s, 1), static_cast<double>(p.layer[static_cast<size_t>(s)] + 1)});
    }
    out.push_back(tr);
  }
  return out;
}

std::string bound_map_script(const PolicyTable& t, const VerificationData* v) {
  check(t, "bound map");
  const std::string stem = "bound_map_" + t.problem_name;
  std::ostringstream s;
  s << "set title " << gnuplot_quote("Guaranteed P(" + t.dfa.formula + ") from x0: " + policy_label(t)) << "\n";
  s << axes(t) << "set cbrange [0:1]\nset cblabel 'lower bound'\n";
  s << "set palette defined (0 '#f7fbff', 0.25 '#c6dbef', 0.5 '#6baed6', 0.75 '#2171b5', 1 '#08306b')\n";
  s << "set key outside bottom center horizontal\n" << region_labels(t);
  s << "plot " << gnuplot_quote(stem + ".dat") << " using 1:2:3 " << image_style(t) << " notitle, \\\n"
    << "     " << gnuplot_quote(stem + "_regions.dat")
    << " using 2:3 with lines lw 2.2 lc rgb '#d62728' title 'regions'";
  if (v && !v->trajectories.empty()) {
    const std::string tr = gnuplot_quote(stem + "_trajectories.dat");
    s << ", \\\n     " << tr << " using 3:4 with linespoints lw 1.4 pt 7 ps 0.35 lc rgb '#ff7f0e' title 'sample runs (x)', \\\n"
      << "     " << tr << " using ($2 == 0 ? $3 : NaN):4 with points pt 9 ps 1.4 lc rgb '#000000' title 'start'";
  }
  s << "\n";
  return s.str();
}

Figure bound_map(const PolicyTable& t, const VerificationData* v) {
  Figure f;
  f.name = "bound_map_" + t.problem_name;
  f.title = "Guaranteed satisfaction probability over x0 (heat map) of " + t.problem_name;
  f.data = bound_map_data(t, v);
  f.script = bound_map_script(t, v);
  f.width = 820;
  f.height = 760;
  return f;
}

std::vector<DataTable> policy_map_data(const PolicyTable& t) {
  check(t, "policy map");
  const std::string stem = "policy_map_" + t.problem_name;
  DataTable layer;
  layer.file = stem + "_layer.dat";
  layer.notes = {"layer a run from x0 = cell centre starts in (1-based; NaN where the bound is 0: no decision matters), " +
                 policy_label(t)};
  layer.columns = {"x1", "x2", "start_layer"};
  const std::int64_t block = t.cells[1];
  for (std::int64_t c = 0; c < t.num_cells(); ++c) {
    if (c > 0 && c % block == 0) layer.rows.emplace_back();
    const Eigen::VectorXd x = state_center(t, c);
    const int l = t.initial_layer[static_cast<size_t>(c)];
    const bool decided = t.inside[static_cast<size_t>(c)] && l >= 0 && t.initial_lower_bound[static_cast<size_t>(c)] > 0;
    layer.rows.push_back({x(0), x(1), decided ? l + 1.0 : nan});
  }
  DataTable arrows;
  arrows.file = stem + "_arrows.dat";
  arrows.notes = {"first abstract input u_hat from x0 = cell centre (every k-th cell); dx = u_hat scaled for drawing"};
  arrows.columns = {"x1", "x2", "u1", "u2", "dx1", "dx2"};
  const int k0 = std::max(1, (t.cells[0] + 23) / 24), k1 = std::max(1, (t.cells[1] + 23) / 24);
  double umax = 0;
  for (Eigen::Index u = 0; u < t.inputs.rows(); ++u) umax = std::max(umax, t.inputs.row(u).head(std::min<Eigen::Index>(2, t.inputs.cols())).norm());
  const double spacing = std::min(k0 * t.widths(0), k1 * t.widths(1));
  const double scale = umax > 0 ? 0.8 * spacing / umax : 0.0;
  for (std::int64_t c = 0; c < t.num_cells(); ++c) {
    const std::int64_t i0 = c / block, i1 = c % block;
    if (i0 % k0 != k0 / 2 || i1 % k1 != k1 / 2) continue;
    const auto s = static_cast<size_t>(c);
    const int l = t.initial_layer[s], q = t.initial_dfa_state[s];
    if (!t.inside[s] || l < 0 || q < 0 || !(t.initial_lower_bound[s] > 0)) continue;  // bound 0: any input
    const int u = t.input[static_cast<size_t>(t.index(l, q, c))];
    if (u < 0) continue;
    const Eigen::VectorXd x = state_center(t, c);
    const double u1 = t.inputs(u, 0), u2 = t.inputs.cols() > 1 ? t.inputs(u, 1) : 0.0;
    arrows.rows.push_back({x(0), x(1), u1, u2, u1 * scale, u2 * scale});
  }
  return {layer, arrows, regions_table(t, stem + "_regions.dat")};
}

std::string policy_map_script(const PolicyTable& t) {
  check(t, "policy map");
  const std::string stem = "policy_map_" + t.problem_name;
  const int L = t.num_layers();
  std::ostringstream s;
  s << "set title " << gnuplot_quote("Policy of " + policy_label(t) + "\nstart layer (colour) and first input û (arrows); white: bound 0, or already decided")
    << "\n";
  s << axes(t) << "set cbrange [0.5:" << L + 0.5 << "]\nset cbtics 1\nset cblabel 'start layer'\n";
  s << "set palette defined (";
  for (int j = 1; j <= L; ++j) s << (j > 1 ? ", " : "") << j - 1 << " '" << series_colour(j - 1) << "'";
  if (L == 1) s << ", 1 '" << series_colour(0) << "'";
  s << ")\nset palette maxcolors " << std::max(L, 1) << "\n";
  s << "set key outside bottom center horizontal\n" << region_labels(t);
  s << "plot " << gnuplot_quote(stem + "_layer.dat") << " using 1:2:3 " << image_style(t) << " notitle, \\\n"
    << "     " << gnuplot_quote(stem + "_regions.dat") << " using 2:3 with lines lw 2.2 lc rgb '#000000' title 'regions', \\\n"
    << "     " << gnuplot_quote(stem + "_arrows.dat")
    << " using 1:2:5:6 with vectors head size 0.08,20 filled lw 1.2 lc rgb '#202020' title 'û (scaled)'\n";
  return s.str();
}

Figure policy_map(const PolicyTable& t) {
  Figure f;
  f.name = "policy_map_" + t.problem_name;
  f.title = "Policy (start layer and first input) of " + t.problem_name;
  f.data = policy_map_data(t);
  f.script = policy_map_script(t);
  f.width = 820;
  f.height = 760;
  return f;
}

}  // namespace mlsr::plots
