// The layer search's ε–δ curve on [ε_low, ε_high] (log-spaced points and the ε-labels'
// breakpoints, coarse first) and the quantification caches every candidate's δ comes from
// (one self- or cross-pair per (ε_i, ε_j), or one quantify_layers per ε list). See search_state.hpp.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "common/core/error.hpp"
#include "synth/search/search_state.hpp"

namespace mlsr::layer_search {

void Search::sweep() {
  const int points = std::max(2, options_.sweep_points);
  const double lo = result_.epsilon_low, hi = result_.epsilon_high;
  std::vector<double> epsilons;
  for (int k = 0; k < points; ++k) {
    // Log-spaced, coarse first.
    epsilons.push_back(hi <= lo ? hi : hi * std::pow(lo / hi, static_cast<double>(k) / (points - 1)));
    if (hi <= lo) break;
  }
  // Label breakpoints: up to four times as many as the curve's points (the bound jumps there;
  // between two of them the labels do not change).
  for (double b : label_breakpoints(lo, hi, 4 * points)) epsilons.push_back(b);
  std::sort(epsilons.begin(), epsilons.end(), std::greater<>());
  epsilons.erase(std::unique(epsilons.begin(), epsilons.end()), epsilons.end());
  for (const double epsilon : epsilons) {
    const auto t = Clock::now();
    const PairSimilarity p = default_relation() ? pair(epsilon, epsilon) : self_pair_of(epsilon);
    SweepPoint s;
    s.epsilon = epsilon;
    s.feasible = p.feasible && p.delta < 1.0;
    s.delta = p.feasible ? p.delta : 1.0;
    s.r = p.feasible ? p.r : std::numeric_limits<double>::infinity();
    s.lambda = p.lambda;
    s.D = set_.D;
    result_.sweep.push_back(s);
    if (!s.feasible) {
      EvaluatedConfiguration c;
      c.index = static_cast<int>(configurations().size());
      c.stage = "sweep";
      c.epsilon = {epsilon};
      c.cover = {std::nullopt};
      c.delta = Eigen::MatrixXd::Constant(1, 1, s.delta);
      c.bound_at_initial_state = std::numeric_limits<double>::quiet_NaN();
      c.seconds = std::chrono::duration<double>(Clock::now() - t).count();
      c.failure = "LMI infeasible for the self-pair (" + (p.failure.empty() ? std::string("δ = 1") : p.failure) + ")";
      result_.configurations.push_back(c);
    }
  }
}

// The ε just below the distances from cell centres' outputs to the region
// faces (along each output axis), within [lo, hi]: there an ε-ball stops
// crossing a boundary, so the ε-labels of a whole row of cells get sharper
// and the bound jumps. At most `count` of them, evenly picked, coarse first.
std::vector<double> Search::label_breakpoints(double lo, double hi, int count) {
  // The grid's outputs against the grid problem's regions (with a reduction: C_r x_r
  // against the regions shifted by −Cc), composed precision ε + ε_r.
  const Eigen::MatrixXd outputs = base_.grid.centers() * base_.model.C.transpose();
  std::vector<double> d;
  for (const Region& r : base_.grid_problem.regions)
    for (Eigen::Index axis = 0; axis < outputs.cols(); ++axis)
      for (double face : {r.box.lower(axis), r.box.upper(axis)})
        for (Eigen::Index c = 0; c < outputs.rows(); ++c) {
          const double distance =
              (std::abs(outputs(c, axis) - face) - reduction_radius(axis)) / label_radius(axis) * (1.0 - 1e-6);
          if (distance >= lo && distance <= hi) d.push_back(distance);
        }
  std::sort(d.begin(), d.end(), std::greater<>());
  std::vector<double> unique;
  for (double x : d)
    if (unique.empty() || x < unique.back() * (1.0 - 1e-6)) unique.push_back(x);
  breakpoints_ = unique;
  if (static_cast<int>(unique.size()) <= count) return unique;
  std::vector<double> picked;
  for (int k = 0; k < count; ++k)
    picked.push_back(unique[static_cast<size_t>(std::llround(static_cast<double>(k) * (unique.size() - 1) / (count - 1)))]);
  return picked;
}

const PairSimilarity& Search::pair(double from, double to) {
  auto key = std::make_pair(from, to);
  auto it = pairs_.find(key);
  if (it == pairs_.end()) it = pairs_.emplace(key, quantify_pair(system_, set_.D, from, to)).first;
  return it->second;
}

// Box or interface: the layers' similarity from the synthesis's own quantifier
// (quantify_layers on similarity_input of the grid problem), once per ε list.
const LayerSimilarity& Search::layers_of(const std::vector<double>& epsilon) {
  auto it = layer_sets_.find(epsilon);
  if (it != layer_sets_.end()) return it->second;
  Problem& gp = base_.grid_problem;
  gp.layers.clear();
  for (double e : epsilon) {
    LayerSpec l;
    l.epsilon = e;
    gp.layers.push_back(l);
  }
  LayerSimilarity s = quantify_layers(similarity_input(gp, base_.model, base_.grid, base_.choice.method));
  return layer_sets_.emplace(epsilon, std::move(s)).first->second;
}

// Box or interface: a single layer's self-pair, as quantify_layers gives it (its first warning
// says why it is infeasible; a refusal of the quantifier is an infeasible point).
PairSimilarity Search::self_pair_of(double epsilon) {
  PairSimilarity p;
  try {
    const LayerSimilarity& s = layers_of({epsilon});
    p.delta = s.delta(0, 0);
    p.feasible = p.delta < 1.0;
    p.r = s.r(0, 0);
    p.lambda = s.lambda(0, 0);
    if (!p.feasible && !s.warnings.empty()) p.failure = s.warnings.front();
  } catch (const Error& e) {
    if (e.kind() != ErrorKind::bad_input) throw;
    p.feasible = false;
    p.failure = e.what();
  }
  return p;
}

}  // namespace mlsr::layer_search
