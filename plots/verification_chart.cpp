#include "plots/verification_chart.hpp"

#include <sstream>

#include "common/core/error.hpp"

namespace mlsr::plots {

std::vector<DataTable> verification_chart_data(const VerificationData& v) {
  const auto m = v.x0.rows();
  const auto n = v.x0.cols();
  if (static_cast<size_t>(m) != v.lower_bound.size() || v.empirical.size() != v.lower_bound.size())
    throw Error("verification chart: inconsistent measurement sizes");
  DataTable d;
  d.file = "verification.dat";
  std::ostringstream note;
  note << v.samples << " samples per initial state; two-sided Clopper–Pearson intervals, family confidence "
       << v.confidence << " (Bonferroni over " << m << " states)";
  d.notes = {"verification of " + v.problem_name + ": " + (v.pass ? "PASS" : "FAIL"), note.str()};
  if (n == 1) d.columns = {"x0"};
  else
    for (Eigen::Index k = 0; k < n; ++k) d.columns.push_back("x0_" + std::to_string(k + 1));
  for (const char* c : {"lower_bound", "empirical", "ci_low", "ci_high", "pass"}) d.columns.push_back(c);
  for (Eigen::Index s = 0; s < m; ++s) {
    std::vector<double> row;
    for (Eigen::Index k = 0; k < n; ++k) row.push_back(v.x0(s, k));
    const auto i = static_cast<size_t>(s);
    row.insert(row.end(), {v.lower_bound[i], v.empirical[i], v.ci_low[i], v.ci_high[i],
                           static_cast<double>(v.state_pass[i])});
    d.rows.push_back(row);
  }
  DataTable e;
  e.file = "verification_exits.dat";
  e.notes = {"exit rates per switch (i, j): steps that started in R_i and ended outside R_j, against delta_ij"};
  e.columns = {"pair", "from", "to", "delta", "exit_rate", "ci_low", "ci_high", "steps"};
  int k = 0;
  for (Eigen::Index a = 0; a < v.delta.rows(); ++a)
    for (Eigen::Index b = 0; b < v.delta.cols(); ++b)
      e.rows.push_back({static_cast<double>(++k), static_cast<double>(a + 1), static_cast<double>(b + 1),
                        v.delta(a, b), v.exit_rate(a, b), v.exit_ci_low(a, b), v.exit_ci_high(a, b),
                        v.exit_steps(a, b)});
  return {d, e};
}

std::string verification_chart_script(const VerificationData& v, const std::string& suffix) {
  const std::string main_file = "'verification" + suffix + ".dat'", exit_file = "'verification_exits" + suffix + ".dat'";
  const auto n = v.x0.cols();
  const int c = static_cast<int>(n);  // first value column is c + 1
  const std::string b = std::to_string(c + 1), emp = std::to_string(c + 2), lo = std::to_string(c + 3),
                    hi = std::to_string(c + 4), ok = std::to_string(c + 5);
  std::ostringstream s;
  s << "set multiplot layout 2,1 title "
    << gnuplot_quote("Verification of " + v.problem_name + ": " + (v.pass ? "PASS" : "FAIL") + " (" +
                     std::to_string(v.samples) + " runs per initial state)")
    << "\n";
  s << "set lmargin 10\nset rmargin 4\n";
  s << "set size 1,0.68\nset origin 0,0.30\n";
  s << "set yrange [-0.02:1.08]\nset key " << (n == 1 ? "bottom left" : "top left") << "\n";
  if (n == 1) {
    s << "set xlabel 'initial state x0'\nset ylabel 'probability'\n";
    s << "set title 'guaranteed lower bound vs. measured frequency (bars: confidence intervals)'\n";
    s << "plot " << main_file << " using 1:" << b << " with lines lw 2 lc rgb '#000000' title "
      << gnuplot_quote(v.checked_horizon > 0 ? "lower bound within " + std::to_string(v.checked_horizon) + " steps (guarantee)"
                                            : std::string("lower bound (guarantee)"))
      << ", \\\n"
      << "     '' using 1:" << emp << ":" << lo << ":" << hi
      << " with yerrorbars pt 7 ps 0.45 lc rgb '#1f77b4' title 'empirical frequency', \\\n"
      << "     '' using 1:($" << ok << " == 0 ? $" << emp << " : NaN):" << lo << ":" << hi
      << " with yerrorbars pt 7 ps 0.9 lc rgb '#d62728' title 'violated (bound above interval)'\n";
  } else {
    s << "set xrange [-0.02:1.02]\nset size ratio 0\nset xlabel 'guaranteed lower bound'\nset ylabel 'empirical frequency'\n";
    s << "set title 'each initial state: measured frequency against its bound (pass: interval reaches the diagonal)'\n";
    s << "plot x with lines dt 2 lc rgb '#808080' title 'frequency = bound', \\\n"
      << "     " << main_file << " using " << b << ":" << emp << ":" << lo << ":" << hi
      << " with yerrorbars pt 7 ps 0.45 lc rgb '#1f77b4' title 'initial states', \\\n"
      << "     '' using " << b << ":($" << ok << " == 0 ? $" << emp << " : NaN):" << lo << ":" << hi
      << " with yerrorbars pt 7 ps 0.9 lc rgb '#d62728' title 'violated'\n";
    s << "set xrange [*:*]\n";
  }
  const auto pairs = v.delta.rows() * v.delta.cols();
  s << "set size 1,0.30\nset origin 0,0\nset title 'per-step exit rate of each switch i→j against its δ_ij'\n";
  s << "set xrange [0.5:" << pairs + 0.5 << "]\nset yrange [0:*]\nset xlabel ''\nset ylabel 'rate'\n";
  s << "set xtics (";
  int k = 0;
  for (Eigen::Index a = 0; a < v.delta.rows(); ++a)
    for (Eigen::Index bb = 0; bb < v.delta.cols(); ++bb, ++k)
      s << (k ? ", " : "") << gnuplot_quote(std::to_string(a + 1) + "→" + std::to_string(bb + 1)) << " " << k + 1;
  s << ")\nset key top right\n";
  s << "plot " << exit_file << " using 1:4:(0.3) with boxes fs solid 0.25 lc rgb '#ff7f0e' title 'δ_ij (claimed)', \\\n"
    << "     '' using 1:($8 > 0 ? $5 : NaN):6:7 with yerrorbars pt 7 ps 0.8 lc rgb '#1f77b4' title 'measured exit rate', \\\n"
    << "     '' using 1:(0):($8 > 0 ? '' : 'never used') with labels offset 0,1 tc rgb '#808080' notitle\n";
  s << "unset multiplot\n";
  return s.str();
}

Figure verification_chart(const VerificationData& v) {
  Figure f;
  f.name = "verification";
  f.title = "Verification: measured satisfaction against the guarantee";
  f.data = verification_chart_data(v);
  f.script = verification_chart_script(v);
  f.height = 760;
  return f;
}

}  // namespace mlsr::plots
