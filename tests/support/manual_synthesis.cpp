#include "support/manual_synthesis.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/logic/epsilon_labels.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/model/slab_partition.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "synth/pipeline/progress_stage.hpp"
#include "synth/dp/robust_dp.hpp"

namespace mlsr {

ManualSynthesis manual_synthesis(const std::string& text, const Eigen::MatrixXd& delta, double slack) {
  ManualSynthesis s;
  s.problem = s.grid_problem = parse_problem(text);
  s.model = make_linear_model(s.problem.model);
  s.grid = make_grid(s.problem, s.model);
  s.inputs = make_input_points(s.problem.input_space, s.problem.input_points);
  s.choice.method = s.problem.abstraction_method == AbstractionMethod::automatic ? AbstractionMethod::exact
                                                                                  : s.problem.abstraction_method;
  const double tol = s.problem.truncation_tolerance;
  const std::int64_t limit = std::int64_t{1} << 32;
  // The dense checks below read the exact rows (in every mode).
  s.exact_rows = build_abstraction(s.model, s.grid, s.inputs, tol, limit);
  if (s.choice.method == AbstractionMethod::separable) s.abstraction = build_separable_abstraction(s.model, s.grid, s.inputs, tol, limit);
  else if (s.choice.method == AbstractionMethod::snapped) s.abstraction = build_snapped_abstraction(s.model, s.grid, s.inputs, tol, limit);
  else s.abstraction = s.exact_rows;
  s.dfa = problem_dfa(s.problem);
  s.layers = make_layer_structure(s.problem, s.model, s.grid, s.dfa);
  const Eigen::MatrixXd outputs = s.grid.centers() * s.model.C.transpose();
  for (const auto& layer : s.problem.layers) s.successors.push_back(epsilon_successors(s.dfa, outputs, layer.epsilon, s.problem.regions));
  s.delta = delta;
  RobustDpSettings dp;
  dp.tolerance = s.problem.synthesis_tolerance;
  dp.max_iterations = s.problem.max_iterations;
  dp.row_cells = slab_row_cells(s.grid.cells);
  s.dp = solve_robust_dp(s, s.layers, dp);
  if (slack > 0.0) apply_progress_optimisation(s, dp, slack);
  return s;
}

std::vector<double> dense_value(const ManualSynthesis& s, const std::vector<std::int32_t>& input,
                                const std::vector<std::int32_t>& next_layer, const DenseEvaluation& how) {
  const bool optimise = how.optimise;
  const RobustDpResult& r = s.dp;
  const int L = r.num_layers, Q = r.num_states, M = s.exact_rows.num_inputs();
  const std::int64_t N = r.num_cells;
  const bool undecided = how.undecided;  // u: 1 at the start, 0 where decided, max over Q⁺, no cost
  std::vector<double> V(r.value.size(), 0.0);
  for (size_t k = 0; k < V.size(); ++k)
    if (input[k] < 0) V[k] = !undecided && s.dfa.accepting[static_cast<size_t>(k / static_cast<size_t>(N) % static_cast<size_t>(Q))] ? 1.0 : 0.0;
    else if (undecided) V[k] = 1.0;
  std::vector<double> next = V;
  auto v_at = [&](std::int64_t cell, int q, int j) {
    if (s.dfa.accepting[static_cast<size_t>(q)]) return undecided ? 0.0 : 1.0;
    if (s.dfa.sink[static_cast<size_t>(q)]) return 0.0;
    double best = 0.0;
    if (how.controller_values) {  // the controller's layer: the best by its values, ties → lowest k
      int layer = -1;
      double value = 0.0;
      for (int k = 0; k <= j; ++k)
        if (s.layers.present(k, cell, q) && (layer < 0 || (*how.controller_values)[static_cast<size_t>(r.index(k, q, cell))] > value))
          layer = k, value = (*how.controller_values)[static_cast<size_t>(r.index(k, q, cell))];
      return layer < 0 ? 0.0 : V[static_cast<size_t>(r.index(layer, q, cell))];
    }
    for (int k = 0; k <= j; ++k)
      if (s.layers.present(k, cell, q)) best = std::max(best, V[static_cast<size_t>(r.index(k, q, cell))]);
    return best;
  };
  auto candidate = [&](int i, int q, std::int64_t c, int u, int j) {
    double sum = 0.0;
    for (TransitionMatrix::InnerIterator it(s.exact_rows.transitions[static_cast<size_t>(u)], c); it; ++it) {
      const auto next_states = s.successors[static_cast<size_t>(j)].at(it.col(), q);
      double worst = next_states.empty() || undecided ? 0.0 : 1.0;
      for (std::int32_t q2 : next_states) worst = undecided ? std::max(worst, v_at(it.col(), q2, j)) : std::min(worst, v_at(it.col(), q2, j));
      sum += it.value() * worst;
    }
    return undecided ? sum : std::clamp(sum - s.delta(i, j), 0.0, 1.0);
  };
  const std::int64_t sweeps = how.sweeps >= 0 ? how.sweeps : 1000000;
  for (std::int64_t sweep = 0; sweep < sweeps; ++sweep) {
    double change = 0.0;
    for (int i = 0; i < L; ++i)
      for (int q = 0; q < Q; ++q)
        for (std::int64_t c = 0; c < N; ++c) {
          const auto k = static_cast<size_t>(r.index(i, q, c));
          if (input[k] < 0) continue;
          double v = 0.0;
          if (!optimise) {
            v = candidate(i, q, c, input[k], next_layer[k]);
          } else {
            for (int u = 0; u < M; ++u)
              for (int j = 0; j < L; ++j) {
                if (s.layers.switching == SwitchingMode::fixed && j != s.layers.fixed_next[static_cast<size_t>(i)][static_cast<size_t>(c)]) continue;
                v = std::max(v, candidate(i, q, c, u, j));
              }
          }
          next[k] = v;
          change = std::max(change, std::abs(next[k] - V[k]));
        }
    std::swap(V, next);
    if (how.sweeps < 0 && change < 1e-14) break;
  }
  return V;
}

std::string random_text(std::mt19937_64& rng, int dim, const std::string& formula, int layers, bool fixed, double slack) {
  std::uniform_real_distribution<double> a(-0.6, 0.9), b(0.3, 1.0), sigma(0.3, 1.0);
  std::uniform_int_distribution<int> cells(4, dim == 1 ? 12 : 6);
  auto row = [&](auto gen) {
    std::ostringstream r;
    r << "[";
    for (int i = 0; i < dim; ++i) r << (i ? ", " : "") << gen(i);
    r << "]";
    return r.str();
  };
  std::ostringstream s;
  s << "[model]\nA = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? a(rng) : 0.0; });
  s << "]\nB = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? b(rng) : 0.0; });
  s << "]\nC = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? 1.0 : 0.0; });
  s << "]\nBw = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? sigma(rng) : 0.0; });
  s << "]\n[state_space]\nlower = " << row([](int) { return -4.0; }) << "\nupper = " << row([](int) { return 4.0; })
    << "\ncells = " << row([&](int) { return cells(rng); }) << "\n";
  s << "[inputs]\nlower = " << row([](int) { return -1.0; }) << "\nupper = " << row([](int) { return 1.0; })
    << "\npoints = " << row([](int) { return 3; }) << "\n[abstraction]\ntolerance = 1e-12\nmethod = \"exact\"\n";
  s << "[spec]\nformula = \"" << formula << "\"\n";
  s << "[spec.regions.p1]\nlower = " << row([](int) { return 1.0; }) << "\nupper = " << row([](int) { return 3.0; }) << "\n";
  s << "[spec.regions.p2]\nlower = " << row([](int d) { return d == 0 ? -3.0 : -4.0; }) << "\nupper = " << row([](int d) { return d == 0 ? -1.0 : 4.0; }) << "\n";
  s << "[spec.regions.p3]\nlower = " << row([](int) { return -1.0; }) << "\nupper = " << row([](int) { return 0.5; }) << "\n";
  for (int i = 0; i < layers; ++i) s << "[[layers]]\nepsilon = " << 0.4 / (i + 1) << "\n";
  if (fixed) {
    s << "[switching]\nmode = \"fixed\"\n";
    for (int i = 1; i <= layers; ++i) {
      if (i < layers)
        s << "[[switching.rules]]\nfrom = " << i << "\nto = " << i + 1 << "\nregion = { lower = "
          << row([](int) { return -4.0; }) << ", upper = " << row([](int d) { return d == 0 ? 0.0 : 4.0; }) << " }\n";
      s << "[[switching.rules]]\nfrom = " << i << "\nto = " << i << "\n";
    }
  }
  s << "[synthesis]\ntolerance = 1e-11\nmax_iterations = 100000\nprogress_slack = " << slack << "\n";
  return s.str();
}

}  // namespace mlsr
