#include "plots/tradeoff_chart.hpp"

#include <algorithm>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr::plots {

std::vector<DataTable> tradeoff_chart_data(const std::vector<SweepRow>& sweep, const PolicyTable* policy) {
  if (sweep.empty()) throw Error("trade-off chart: the sweep has no points");
  DataTable d;
  d.file = "tradeoff.dat";
  d.notes = {"single-layer similarity: delta of the self-pair for precision epsilon (1 when infeasible)"};
  d.columns = {"epsilon", "delta", "feasible", "r"};
  for (const auto& r : sweep) d.rows.push_back({r.epsilon, r.delta, r.feasible ? 1.0 : 0.0, r.r});
  std::sort(d.rows.begin(), d.rows.end());
  DataTable l;
  l.file = "tradeoff_layers.dat";
  l.columns = {"epsilon", "delta", "from", "to"};
  if (policy) {
    l.notes = {"layers of " + policy->problem_name + ": (epsilon_j, delta_ij) for i <= j"};
    for (int i = 0; i < policy->num_layers(); ++i)
      for (int j = i; j < policy->num_layers(); ++j)
        l.rows.push_back({policy->epsilon(j), policy->delta(i, j), static_cast<double>(i + 1),
                          static_cast<double>(j + 1)});
  }
  return {d, l};
}

std::string tradeoff_chart_script(const std::vector<SweepRow>& sweep, const PolicyTable* policy) {
  double emax = 0;
  for (const auto& r : sweep) emax = std::max(emax, r.epsilon);
  std::ostringstream s;
  s << "set title 'Precision–deviation trade-off: δ of one layer with precision ε'\n";
  s << "set xlabel 'output precision ε'\nset ylabel 'deviation δ (probability of leaving the relation per step)'\n";
  s << "set yrange [-0.02:1.05]\nset xrange [0:" << emax * 1.05 << "]\nset key top right\n";
  s << "plot 'tradeoff.dat' using 1:2 with linespoints lw 1.8 pt 7 ps 0.6 lc rgb '#1f77b4' title 'δ_11(ε), single layer', \\\n"
    << "     'tradeoff.dat' using 1:($3 == 0 ? $2 : NaN) with points pt 2 ps 1.2 lc rgb '#d62728' title 'infeasible (δ = 1)'";
  if (policy && policy->num_layers() > 0) {
    s << ", \\\n     'tradeoff_layers.dat' using 1:($3 == $4 ? $2 : NaN) with points pt 9 ps 1.8 lc rgb '#ff7f0e' title "
      << gnuplot_quote("layers of " + policy->problem_name + ": (ε_i, δ_ii)");
    if (policy->num_layers() > 1)
      s << ", \\\n     'tradeoff_layers.dat' using 1:($3 != $4 ? $2 : NaN) with points pt 5 ps 1.4 lc rgb '#2ca02c' "
           "title 'switches: (ε_j, δ_ij), i < j'";
    s << ", \\\n     'tradeoff_layers.dat' using 1:2:(sprintf('%d→%d', $3, $4)) with labels offset 1.2,0.9 "
         "tc rgb '#404040' notitle";
  }
  s << "\n";
  return s.str();
}

Figure tradeoff_chart(const std::vector<SweepRow>& sweep, const PolicyTable* policy) {
  Figure f;
  f.name = "tradeoff";
  f.title = "ε–δ trade-off of the similarity quantification";
  f.data = tradeoff_chart_data(sweep, policy);
  f.script = tradeoff_chart_script(sweep, policy);
  return f;
}

}  // namespace mlsr::plots
