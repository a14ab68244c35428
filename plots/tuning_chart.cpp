#include "plots/tuning_chart.hpp"

#include <cmath>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr::plots {

std::vector<DataTable> tuning_chart_data(const LayerSearchResult& search) {
  if (search.configurations.empty()) throw Error("tuning chart: the search evaluated no configuration");
  DataTable d;
  d.file = "tuning.dat";
  d.notes = {"layer search: objective = " + search.objective_name + " (the bound it maximises) per configuration",
             "winner: configuration " + std::to_string(search.winner)};
  d.columns = {"index", "objective", "bound_at_initial_state", "mean_bound", "layers", "evaluated", "ranking", "winner",
               "seconds"};
  for (const auto& c : search.configurations)
    d.rows.push_back({static_cast<double>(c.index), c.objective, c.bound_at_initial_state, c.mean_bound,
                      static_cast<double>(c.epsilon.size()), c.evaluated ? 1.0 : 0.0, c.ranking ? 1.0 : 0.0,
                      c.index == search.winner ? 1.0 : 0.0, c.seconds});
  return {d};
}

std::string tuning_chart_script(const LayerSearchResult& search) {
  double top = 0.0;
  for (const auto& c : search.configurations) top = std::max(top, c.objective);
  const auto n = search.configurations.size();
  std::ostringstream s;
  s << "set title " << gnuplot_quote("Layer search: " + search.objective_name + " bound per evaluated configuration") << "\n";
  s << "set xlabel 'configuration (evaluation order)'\nset ylabel "
    << gnuplot_quote(search.objective_name == "mean" ? "mean lower bound over the cell centres"
                                                     : "lower bound at the initial state")
    << "\n";
  s << "set xrange [-1:" << n << "]\nset yrange [0:" << std::max(0.05, 1.1 * top) << "]\n";
  s << "set style fill solid 0.8 noborder\nset boxwidth 0.8\nset key top left\nset grid ytics\n";
  s << "plot 'tuning.dat' using 1:(($6 == 1 && $5 == 1 && $8 == 0) ? $2 : NaN) with boxes lc rgb '"
    << series_colour(0) << "' title '1 layer', \\\n"
    << "     'tuning.dat' using 1:(($6 == 1 && $5 == 2 && $8 == 0) ? $2 : NaN) with boxes lc rgb '" << series_colour(1)
    << "' title '2 layers', \\\n"
    << "     'tuning.dat' using 1:(($6 == 1 && $5 >= 3 && $8 == 0) ? $2 : NaN) with boxes lc rgb '" << series_colour(2)
    << "' title '3–4 layers', \\\n"
    << "     'tuning.dat' using 1:($6 == 0 ? 0.01 * " << std::max(0.05, 1.1 * top)
    << " : NaN) with points pt 2 ps 1.2 lc rgb '#808080' title 'refused (LMI infeasible)', \\\n"
    << "     'tuning.dat' using 1:($8 == 1 ? $2 : NaN) with boxes lc rgb '#d62728' title 'winner (full resolution)', \\\n"
    << "     'tuning.dat' using 1:($8 == 1 ? $2 : NaN):(sprintf('%.4f', $2)) with labels offset 0,0.8 notitle\n";
  return s.str();
}

Figure tuning_chart(const LayerSearchResult& search) {
  Figure f;
  f.name = "tuning";
  f.title = "Layer search: bound per evaluated configuration, winner highlighted";
  f.data = tuning_chart_data(search);
  f.script = tuning_chart_script(search);
  return f;
}

}  // namespace mlsr::plots
