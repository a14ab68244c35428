#include "plots/run_report.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "plots/figure.hpp"
#include "plots/policy_view.hpp"
#include "verify/steps_statistics.hpp"

namespace mlsr::plots {

namespace {

std::string num(double v, int digits = 4) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

std::string vec(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (Eigen::Index k = 0; k < v.size(); ++k) s += (k ? ", " : "") + num(v(k), 6);
  return s + "]";
}

bool failed(const RunRecord& r) { return r.verification && !r.verification->pass; }

// The layers' relation and interface (SPEC §15), and R_r with a reduction (SPEC §12).
std::string relation_line(const PolicyTable& t) {
  std::ostringstream s;
  if (t.set.shape == RelationShape::box) s << "box |x − x̂|_k ≤ ε_i w_k, w = " << vec(t.set.box) << " (grid frame)";
  else s << "ellipsoid (x − x̂)ᵀ D (x − x̂) ≤ ε_i² (shared D)";
  if (t.K.empty()) {
    s << "; interface u = û";
  } else {
    s << "; interface u = û + K_ij (x − x̂), margin " << vec(t.input_margin);
  }
  if (t.reduction) {
    const ReducedRelation& rel = t.reduction->relation;
    s << "; reduced-order relation R_r: " << relation_shape_name(rel.set.shape) << ", ε_r = " << num(rel.epsilon)
      << ", δ_r = " << num(rel.delta) << ", interface u = u_r + Q x_r + K_r e";
  }
  return s.str();
}

}  // namespace

namespace {

// The steps to acceptance the verifier measured (issue #28): a table over at most 16 initial
// states (the first ones with accepted runs), mean, median and 95th percentile.
void steps_section(std::ostringstream& s, const VerificationData& v) {
  if (v.steps_quantiles.empty()) return;
  const auto m = v.x0.rows();
  s << "Steps to acceptance (accepted runs; figure steps_to_accept):\n\n| x0 | mean | median | 95th percentile |\n|---|---|---|---|\n";
  int shown = 0;
  double sum = 0.0;
  int with_runs = 0;
  for (Eigen::Index st = 0; st < m; ++st) {
    const auto row = static_cast<size_t>(st * steps_quantile_count);
    if (v.steps_quantiles[row] < 0) continue;
    sum += v.steps_mean[static_cast<size_t>(st)];
    ++with_runs;
    if (shown++ >= 16) continue;
    s << "| " << vec(Eigen::VectorXd(v.x0.row(st).transpose())) << " | " << num(v.steps_mean[static_cast<size_t>(st)], 4)
      << " | " << v.steps_quantiles[row + 50] << " | " << v.steps_quantiles[row + 95] << " |\n";
  }
  if (with_runs == 0) s << "| (no accepted run) | | | |\n";
  s << "\n";
  if (with_runs > 1) s << "Mean over the " << with_runs << " initial states with accepted runs: " << num(sum / with_runs, 4) << " steps.\n\n";
}

// The progress optimisation of the synthesis (docs/solver.md, "Steps to acceptance").
void progress_section(std::ostringstream& s, const PolicyTable& t) {
  if (t.progress_slack <= 0.0 || t.expected_steps.empty()) return;
  s << "Progress optimisation: among the actions within η = " << num(t.progress_slack)
    << " of the bound (docs/solver.md), the fewest expected steps; the stored bound is the re-evaluated policy's, at most "
    << num(t.progress_drop, 3) << " below the unrestricted bound (" << t.progress_sweeps << " + "
    << t.progress_evaluation_sweeps << " extra sweeps).";
  if (t.initial_state) {
    const InitialDecision d = initial_decision(t, *t.initial_state);
    if (d.layer >= 0 && d.cell >= 0)
      s << " Expected steps from x0 on the abstraction: "
        << num(t.expected_steps[static_cast<size_t>(t.index(d.layer, d.dfa_state, d.cell))], 4) << ".";
  }
  s << "\n\n";
}

}  // namespace

std::string verification_verdict(const RunRecord& r) {
  if (!r.verification) return "not run";
  const VerificationData& v = *r.verification;
  std::ostringstream s;
  std::int64_t violated = 0;
  for (auto p : v.state_pass) violated += p ? 0 : 1;
  s << (v.pass ? "PASS" : "FAIL") << " (" << v.lower_bound.size() << " initial states × " << v.samples
    << " runs, confidence " << num(v.confidence) << "; ";
  if (v.checked_horizon > 0) s << "bounds within " << v.checked_horizon << " steps; ";
  if (v.pass) {
    s << "no bound above its confidence interval, exit rates within δ";
  } else {
    std::vector<std::string> why;
    if (!v.states_pass) why.push_back(std::to_string(violated) + " bound(s) above the interval");
    if (!v.exits_pass) why.push_back("an exit rate above its δ");
    if (!v.coupling_sound) why.push_back("exits under a holding coupling");
    for (size_t k = 0; k < why.size(); ++k) s << (k ? ", " : "") << why[k];
  }
  s << ")";
  return s.str();
}

std::string run_report(const std::vector<RunRecord>& runs, const std::vector<RenderedFigure>& figures,
                       const std::vector<std::string>& notes) {
  std::ostringstream s;
  s << "# mlsr run:";
  for (size_t k = 0; k < runs.size(); ++k) s << (k ? ", " : " ") << runs[k].table->problem_name;
  s << "\n\n";
  int verified = 0, failures = 0;
  for (const auto& r : runs) {
    verified += r.verification ? 1 : 0;
    failures += failed(r) ? 1 : 0;
  }
  if (verified == 0) {
    s << "Verification: not run (--no-verify)\n\n";
  } else if (runs.size() == 1) {
    s << "Verification: " << verification_verdict(runs.front()) << "\n\n";
  } else {
    s << "Verification: " << (failures ? "FAIL" : "PASS") << " (" << verified - failures << " of " << verified
      << " policies verified without violation";
    if (failures) {
      s << "; failed:";
      for (const auto& r : runs)
        if (failed(r)) s << " " << r.table->problem_name;
    }
    s << ")\n\n";
  }

  // Headline table.
  s << "## Headline\n\n";
  s << "Guaranteed lower bound on the probability that the real system satisfies the specification "
       "(SPEC §6), over the cell centres x0 = x̂ and at the problem's initial state.\n\n";
  s << "| problem | layers ε | max bound | mean bound | bound at x0 | threshold | verification |\n";
  s << "|---|---|---|---|---|---|---|\n";
  for (const auto& r : runs) {
    const PolicyTable& t = *r.table;
    double best = 0, sum = 0;
    std::int64_t count = 0;
    for (std::int64_t c = 0; c < t.num_cells(); ++c) {
      if (!t.inside[static_cast<size_t>(c)]) continue;
      best = std::max(best, t.initial_lower_bound[static_cast<size_t>(c)]);
      sum += t.initial_lower_bound[static_cast<size_t>(c)];
      ++count;
    }
    s << "| " << t.problem_name << " | ";
    for (int i = 0; i < t.num_layers(); ++i) s << (i ? ", " : "") << num(t.epsilon(i));
    s << " | " << num(best) << " | " << num(count ? sum / static_cast<double>(count) : 0.0) << " | ";
    if (t.initial_state) {
      const InitialDecision d = initial_decision(t, *t.initial_state);
      s << num(d.lower_bound, 6) << " at " << vec(*t.initial_state) << " | ";
      if (t.threshold) s << (d.lower_bound >= *t.threshold ? "met" : "NOT met") << " (≥ " << num(*t.threshold) << ")";
      else s << "–";
    } else {
      s << "– | –";
    }
    s << " | " << (r.verification ? (r.verification->pass ? "PASS" : "FAIL") : "not run") << " |\n";
  }
  s << "\n";
  for (const auto& f : figures)
    if (f.name == "bounds" || f.name.rfind("bound_map_", 0) == 0) {
      s << "![" << f.title << "](" << f.png << ")\n\n";
      break;
    }

  for (const auto& r : runs) {
    const PolicyTable& t = *r.table;
    s << "## " << t.problem_name << "\n\n";
    s << "- problem file: `" << r.problem_path << "`";
    if (!r.policy_file.empty()) s << "; policy: `" << r.policy_file << "`";
    if (!r.verify_file.empty()) s << "; measurements: `" << r.verify_file << "`";
    s << "\n";
    s << "- model: n = " << t.state_dim() << " states, m = " << t.B.cols() << " inputs, q = " << t.C.rows()
      << " outputs; X = " << vec(t.state_lower) << " … " << vec(t.state_upper) << "\n";
    s << "- abstraction: " << t.num_cells() << " cells (";
    for (size_t k = 0; k < t.cells.size(); ++k) s << (k ? " × " : "") << t.cells[k];
    s << ", widths " << vec(t.widths) << "), " << t.inputs.rows() << " abstract inputs, truncation tolerance "
      << num(t.truncation_tolerance) << " (dropped mass ≤ " << num(t.max_truncation_bound) << " per row)\n";
    s << "- specification: `" << t.dfa.formula << "`, DFA with " << t.num_states() << " states; regions:";
    for (const auto& g : t.regions) s << " " << g.name << " = " << vec(g.box.lower) << "…" << vec(g.box.upper);
    s << "\n";
    s << "- layers: ";
    for (int i = 0; i < t.num_layers(); ++i) {
      std::int64_t cover = 0;
      for (std::int64_t c = 0; c < t.num_cells(); ++c) cover += t.cover[static_cast<size_t>(i * t.num_cells() + c)];
      s << (i ? "; " : "") << "ε_" << i + 1 << " = " << num(t.epsilon(i)) << " on " << cover << " cells";
    }
    s << "; switching " << (t.optimised_switching ? "optimised" : "fixed (problem rules)") << "\n";
    s << "- relation of every layer: " << relation_line(t) << "\n";
    if (!r.relation_choice.empty()) s << "- relation chosen by \"auto\": " << r.relation_choice << "\n";
    s << "- synthesis: " << t.iterations << " value-iteration sweeps, " << (t.converged ? "converged" : "NOT converged")
      << " (residual " << num(t.residual, 3) << "), " << num(r.synthesis_seconds, 3) << " s\n";
    for (const auto& w : r.warnings) s << "- warning: " << w << "\n";
    s << "\nδ_ij (row = from-layer i, column = to-layer j)" << (r.delta_overridden ? ", **overridden by the problem file**" : "")
      << ":\n\n| i \\ j |";
    for (int j = 0; j < t.num_layers(); ++j) s << " " << j + 1 << " |";
    s << "\n|---|";
    for (int j = 0; j < t.num_layers(); ++j) s << "---|";
    s << "\n";
    for (int i = 0; i < t.num_layers(); ++i) {
      s << "| " << i + 1 << " |";
      for (int j = 0; j < t.num_layers(); ++j) s << " " << num(t.delta(i, j)) << " |";
      s << "\n";
    }
    s << "\n";
    if (t.initial_state) {
      const InitialDecision d = initial_decision(t, *t.initial_state);
      s << "Bound at the initial state x0 = " << vec(*t.initial_state) << ": **" << num(d.lower_bound, 6) << "**";
      if (d.layer >= 0) s << " (starting in layer " << d.layer + 1 << ")";
      if (t.threshold)
        s << "; threshold " << num(*t.threshold) << ": " << (d.lower_bound >= *t.threshold ? "**met**" : "**NOT met**");
      if (t.horizon > 0)  // synth/dp/horizon_bound.hpp: what runs of that many steps can check
        s << "; within " << t.horizon << " steps: " << num(d.horizon_bound, 6);
      s << "\n\n";
    }
    s << "Verification: " << verification_verdict(r) << "\n\n";
    if (r.verification) {
      const VerificationData& v = *r.verification;
      s << "| switch i→j | δ_ij | measured exit rate | upper confidence limit | steps |\n|---|---|---|---|---|\n";
      for (Eigen::Index a = 0; a < v.delta.rows(); ++a)
        for (Eigen::Index b = 0; b < v.delta.cols(); ++b)
          s << "| " << a + 1 << "→" << b + 1 << " | " << num(v.delta(a, b)) << " | " << num(v.exit_rate(a, b))
            << " | " << num(v.exit_ci_high(a, b)) << " | " << num(v.exit_steps(a, b), 10) << " |\n";
      s << "\n";
      steps_section(s, v);
    }
    progress_section(s, t);
  }
  s << "## Figures\n\n";
  for (const auto& f : figures) {
    s << "- [" << f.title << "](" << f.png << ")";
    if (!f.svg.empty()) s << " ([SVG](" << f.svg << "))";
    s << ", data:";
    for (const auto& d : f.data) s << " `" << d << "`";
    s << "\n";
  }
  if (figures.empty()) s << "(none drawn)\n";
  s << "\nHow to read them: docs/figures.md.\n";
  if (!notes.empty()) {
    s << "\n## Notes\n\n";
    for (const auto& n : notes) s << "- " << n << "\n";
  }
  return s.str();
}

}  // namespace mlsr::plots
