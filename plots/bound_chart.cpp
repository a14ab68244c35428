#include "plots/bound_chart.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/core/error.hpp"
#include "plots/policy_view.hpp"

namespace mlsr::plots {

namespace {

void check(const std::vector<const PolicyTable*>& policies) {
  if (policies.empty()) throw Error("bounds chart: no policy given");
  for (const PolicyTable* p : policies)
    if (p->state_dim() != 1)
      throw Error("bounds chart: policy of '" + p->problem_name + "' has a " + std::to_string(p->state_dim()) +
                  "-D state space; the chart over x0 needs 1-D (use the heat maps for 2-D)");
}

std::string region_colour(int k) {
  static const char* c[] = {"#2ca02c", "#d62728", "#9467bd", "#8c564b", "#17becf", "#bcbd22"};
  return c[k % 6];
}

}  // namespace

std::vector<DataTable> bound_chart_data(const std::vector<const PolicyTable*>& policies) {
  check(policies);
  std::vector<DataTable> data;
  for (size_t k = 0; k < policies.size(); ++k) {
    const PolicyTable& t = *policies[k];
    DataTable d;
    d.file = "bounds_" + std::to_string(k + 1) + ".dat";
    d.notes = {"policy " + std::to_string(k + 1) + ": " + policy_label(t),
               "guaranteed lower bound on P(" + t.dfa.formula + ") from x0 = cell centre"};
    d.columns = {"x0", "lower_bound", "layer", "dfa_state"};
    for (std::int64_t c = 0; c < t.num_cells(); ++c) {
      if (!t.inside[static_cast<size_t>(c)]) continue;
      const auto s = static_cast<size_t>(c);
      d.rows.push_back({state_center(t, c)(0), t.initial_lower_bound[s],
                        static_cast<double>(t.initial_layer[s] + 1), static_cast<double>(t.initial_dfa_state[s])});
    }
    std::sort(d.rows.begin(), d.rows.end());
    data.push_back(std::move(d));
  }
  DataTable r;
  r.file = "bounds_regions.dat";
  r.notes = {"regions (atoms) of the specification, pre-images in the state space"};
  r.columns = {"region", "lower", "upper"};
  const auto shapes = region_shapes(*policies.front());
  for (size_t k = 0; k < shapes.size(); ++k)
    r.rows.push_back({static_cast<double>(k + 1), shapes[k].corners[0](0), shapes[k].corners[1](0)});
  data.push_back(r);
  return data;
}

std::string bound_chart_script(const std::vector<const PolicyTable*>& policies) {
  check(policies);
  const PolicyTable& first = *policies.front();
  std::ostringstream s;
  s << "set title " << gnuplot_quote("Guaranteed satisfaction probability of " + first.dfa.formula +
                                       " from x0 (lower bound, cell centres)")
    << "\n";
  s << "set xlabel 'initial state x0'\nset ylabel 'lower bound on P(satisfy)'\n";
  s << "set xrange [" << first.state_lower(0) << ":" << first.state_upper(0) << "]\n";
  s << "set yrange [0:1.08]\nset ytics 0,0.1,1\nset key top left\n";
  const auto shapes = region_shapes(first);
  for (size_t k = 0; k < shapes.size(); ++k) {
    const double lo = shapes[k].corners[0](0), hi = shapes[k].corners[1](0);
    s << "set object " << k + 1 << " rect from " << lo << ", graph 0 to " << hi
      << ", graph 1 behind fc rgb '" << region_colour(static_cast<int>(k)) << "' fs transparent solid 0.15 noborder\n";
    s << "set label " << k + 1 << " " << gnuplot_quote(shapes[k].name) << " at " << (lo + hi) / 2
      << ", graph 0.97 center tc rgb '" << region_colour(static_cast<int>(k)) << "'\n";
  }
  if (first.initial_state) {
    const double x0 = (*first.initial_state)(0);
    s << "set arrow 1 from " << x0 << ", graph 0 to " << x0 << ", graph 1 nohead dt 3 lc rgb '#606060'\n";
    s << "set label 20 'x0 (problem)' at " << x0 << ", graph 0.03 left offset 0.5,0 tc rgb '#606060'\n";
  }
  if (first.threshold) {
    s << "set arrow 2 from graph 0, first " << *first.threshold << " to graph 1, first " << *first.threshold
      << " nohead dt 2 lc rgb '#909090'\n";
    s << "set label 21 'threshold' at graph 0.99, first " << *first.threshold
      << " right offset 0,0.6 tc rgb '#909090'\n";
  }
  static const int point_types[] = {7, 9, 5, -1, 11, 13};
  s << "plot ";
  for (size_t k = 0; k < policies.size(); ++k) {
    const int pt = point_types[k % 6];
    s << (k ? ", \\\n     " : "") << "'bounds_" << k + 1 << ".dat' using 1:2 with "
      << (pt < 0 ? "lines lw 2.2" : "linespoints lw 1.4 ps 0.7 pi 4 pt " + std::to_string(pt))
      << " lc rgb '" << (k == 3 ? std::string("#000000") : series_colour(static_cast<int>(k))) << "' title "
      << gnuplot_quote(policy_label(*policies[k]));
  }
  s << "\n";
  return s.str();
}

Figure bound_chart(const std::vector<const PolicyTable*>& policies) {
  Figure f;
  f.name = "bounds";
  f.title = "Guaranteed satisfaction probability over x0 (paper Fig. 4)";
  f.data = bound_chart_data(policies);
  f.script = bound_chart_script(policies);
  return f;
}

}  // namespace mlsr::plots
