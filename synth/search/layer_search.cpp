// search_layers and tuned_problem_text. See layer_search.hpp and docs/tuning.md.
//
// Why the search is shaped as it is:
//  * With optimised switching, adding a layer or enlarging a cover only adds
//    options to the maximisation of SPEC §6 (T is monotone in the set of
//    present (layer, cell) pairs), so the bound of a layer set is at least
//    the bound of any of its subsets on the same covers. Layers are therefore
//    added greedily, each step keeping the previous set as a fallback: the
//    objective never decreases from one stage to the next.
//  * Covers only save work (smaller DP); a cover is kept when it loses less
//    than cover_tolerance of the objective.
//  * The abstraction does not depend on the layers: it is built once and
//    every candidate reuses it; pairs (ε_i, ε_j) are quantified once each.
//  * The budget holds because no DP can run away with it: each candidate's
//    sweeps are capped by its share of the time left (seconds per sweep are
//    measured on the DPs run so far), and every capped iterate is still a
//    certified lower bound (SPEC §6, docs/solver.md). The final re-synthesis
//    is skipped when the budget is spent and the winner's own evaluation ran
//    with the final's settings (its DP is the one the final would compute).
#include "synth/search/layer_search.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include <toml++/toml.h>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "synth/relation/similarity_box.hpp"
#include "synth/relation/similarity_check.hpp"

namespace mlsr {
namespace {

using Clock = std::chrono::steady_clock;

// A cover is kept when the objective drops by less than this.
constexpr double cover_tolerance = 1e-4;
// "auto" adds a further layer only when it raises the objective by at least this.
constexpr double auto_layer_gain = 1e-3;
// Refinement stops when the relative ε step is below this.
constexpr double refine_min_step = 0.005;
// Problems whose full evaluations take longer than budget / this rank candidates with fewer DP sweeps.
constexpr double ranking_budget_fraction = 25.0;
// A ranking DP stops at this sup-norm change (every iterate is a valid lower bound, SPEC §6);
// on carpark2d_200 it takes 60 of the 108 sweeps and loses 0.004 of 0.554 at x0.
constexpr double ranking_tolerance = 1e-3;
// The add stage first tries, next to each present layer, the candidates nearest to these
// ratios ε_new / ε_k (a finer layer close to a coarse one switches at a small δ_12).
constexpr double add_ratios[] = {0.8, 0.6, 1.25, 0.45, 0.9, 0.3};
// One candidate's DP may take at most this share of the budget (its sweeps are capped by it).
constexpr double candidate_budget_share = 0.2;
// A capped DP gets at least this many sweeps.
constexpr std::int64_t min_capped_sweeps = 10;
// The final is re-run (for the interval check's gap) only when the time left covers this
// multiple of the winner's own evaluation; else that evaluation's DP is taken as it is.
constexpr double final_rerun_margin = 1.2;

std::string format(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

std::string epsilon_list(const std::vector<double>& epsilon) {
  std::string s = "(";
  for (size_t i = 0; i < epsilon.size(); ++i) s += (i ? ", " : "") + format(epsilon[i]);
  return s + ")";
}

struct Candidate {
  std::vector<double> epsilon;            // decreasing
  std::vector<std::optional<Box>> cover;  // per layer
};

// What synthesize_layers changes in a Synthesis: a full evaluation kept so that the
// final can take it instead of computing the same DP again.
struct Outcome {
  Candidate candidate;      // its layers and covers (evaluated with the full settings)
  int configuration = -1;   // its row in the report
  std::vector<LayerSpec> problem_layers, grid_layers;
  std::vector<EpsilonSuccessors> successors;
  LayerStructure layers;
  LayerSimilarity similarity;
  Eigen::MatrixXd delta;
  bool delta_overridden = false;
  std::optional<Eigen::MatrixXd> grid_delta;  // reduction: the grid layers' own δ
  RobustDpResult dp;
  SynthesisTimings seconds;
  std::vector<std::string> warnings;
};

Outcome keep_outcome(const Synthesis& s, const Candidate& candidate, int configuration) {
  Outcome o;
  o.candidate = candidate;
  o.configuration = configuration;
  o.problem_layers = s.problem.layers;
  o.grid_layers = s.grid_problem.layers;
  o.successors = s.successors;
  o.layers = s.layers;
  o.similarity = s.similarity;
  o.delta = s.delta;
  o.delta_overridden = s.delta_overridden;
  if (s.reduction) o.grid_delta = s.reduction->grid_delta;
  o.dp = s.dp;
  o.seconds = s.seconds;
  o.warnings = s.warnings;
  return o;
}

void restore_outcome(Synthesis& s, Outcome&& o) {
  s.problem.layers = std::move(o.problem_layers);
  s.grid_problem.layers = std::move(o.grid_layers);
  s.successors = std::move(o.successors);
  s.layers = std::move(o.layers);
  s.similarity = std::move(o.similarity);
  s.delta = std::move(o.delta);
  s.delta_overridden = o.delta_overridden;
  if (s.reduction && o.grid_delta) s.reduction->grid_delta = std::move(*o.grid_delta);
  s.dp = std::move(o.dp);
  s.seconds = o.seconds;
  s.warnings = std::move(o.warnings);
}

class Search {
 public:
  Search(const Problem& problem, const LayerSearchOptions& options)
      : problem_(problem), options_(options), start_(Clock::now()) {
    const LayersAuto& a = *problem.layers_auto;
    budget_ = stage_budget_ = a.budget_seconds;
    result_.budget_seconds = budget_;
    result_.objective_name = a.objective == LayerObjective::mean ? "mean" : "initial_state";
    max_layers_ = a.most_layers();
  }

  LayerSearchResult run() {
    prepare();
    sweep();
    std::vector<double> feasible;
    for (const auto& p : result_.sweep)
      if (p.feasible) feasible.push_back(p.epsilon);
    if (feasible.empty()) no_feasible_configuration();

    // Stage 1: one layer at each feasible ε of the curve (all of X). The
    // first evaluation also decides whether candidates are ranked with fewer
    // DP sweeps (then it is repeated that way, so that all ranks compare alike).
    // With more layers to add, the single layers get a third of the budget;
    // candidates are taken in spread order so that a cut-off still spans the range.
    feasible = spread(feasible);
    stage_budget_ = max_layers_ == 1 ? budget_ : budget_ / 3.0;
    std::optional<Candidate> best;
    double best_objective = -1.0;
    for (size_t k = 0; k < feasible.size(); ++k) {
      if (best && budget_left_for_one() <= 0) break;
      const Candidate c{{feasible[k]}, {std::nullopt}};
      const bool ranking_before = ranking_iterations_ > 0;
      auto o = evaluate(c, "single");
      if (!ranking_before && ranking_iterations_ > 0) {
        // Ranking just switched on: restart the ranks, so that all compare alike —
        // unless the truncated DP loses half of the bound (the objective needs
        // more sweeps to propagate): then ranking is off for good.
        const auto full = o;
        const auto ranked = evaluate(c, "single");
        if (full && ranked && *ranked >= 0.5 * *full) {
          best.reset();
          best_objective = -1.0;
          o = ranked;
        } else {
          ranking_iterations_ = 0;
          ranking_disabled_ = true;
        }
      }
      if (o && *o > best_objective) {
        best_objective = *o;
        best = c;
      }
    }
    if (!best) no_feasible_configuration();
    // Stage 2: add layers greedily (each step keeps the previous set: the
    // objective is monotone in the layer set), then refine every ε.
    refine(*best, best_objective);
    stage_budget_ = budget_;
    const bool automatic_count = problem_.layers_auto->count == 0;
    for (int layers = 2; layers <= max_layers_; ++layers) {
      if (budget_left_for_one() <= 0) break;
      std::optional<Candidate> step;
      double step_objective = -1.0;
      for (double epsilon : add_order(feasible, best->epsilon)) {
        if (std::find(best->epsilon.begin(), best->epsilon.end(), epsilon) != best->epsilon.end()) continue;
        Candidate c = insert_layer(*best, epsilon);
        const auto o = evaluate(c, "add");
        if (o && *o > step_objective) {
          step_objective = *o;
          step = c;
        }
        if (budget_left_for_one() <= 0) break;
      }
      // A fixed count takes the best addition even when it only ties (it
      // cannot lose: monotone); "auto" only when it gains auto_layer_gain.
      if (!step || step_objective < best_objective - 1e-12 ||
          (automatic_count && step_objective < best_objective + auto_layer_gain))
        break;
      best = step;
      best_objective = step_objective;
      refine(*best, best_objective);
    }
    if (best_objective <= 0.0) no_feasible_configuration();
    // Stage 3: covers for the finer layers, from where they pay off.
    choose_covers(*best, best_objective);
    finish(*best);
    return std::move(result_);
  }

 private:
  const std::vector<EvaluatedConfiguration>& configurations() const { return result_.configurations; }
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  // Seconds left after one more evaluation and the final re-synthesis.
  double budget_left_for_one() const {
    return std::min(budget_, stage_budget_) - elapsed() - typical_evaluation_ - std::max(typical_evaluation_, full_evaluation_);
  }

  // The items reordered so that every prefix spreads over the list: first,
  // last, middle, quarters, … (bit-reversed halving).
  static std::vector<double> spread(const std::vector<double>& items) {
    std::vector<double> out;
    std::vector<char> taken(items.size(), 0);
    auto take = [&](size_t k) {
      if (k < items.size() && !taken[k]) {
        taken[k] = 1;
        out.push_back(items[k]);
      }
    };
    if (items.empty()) return out;
    take(0);
    take(items.size() - 1);
    for (size_t parts = 2; out.size() < items.size(); parts *= 2)
      for (size_t j = 1; j < parts; j += 2) take((items.size() - 1) * j / parts);
    return out;
  }

  void prepare() {
    // ε_high: the largest half of a region's smallest side (output space). A
    // larger ε cannot place a relation ball inside any region.
    double high = 0.0;
    for (const Region& r : problem_.regions) high = std::max(high, 0.5 * (r.box.upper - r.box.lower).minCoeff());
    if (!(high > 0.0)) high = 0.5 * (problem_.state_space.upper - problem_.state_space.lower).minCoeff();
    // The abstraction method is chosen (and its memory checked) for the largest layer count tried.
    Problem sized = problem_;
    const bool reduced = problem_.reduction.has_value();
    double top = 1.0;
    if (reduced) {
      // One quantification of R_r serves every candidate (docs/reduction.md): its box of x_r
      // covers grid layers up to cover_epsilon (the problem's, or ε_high), with the D of a
      // layer-1 self-pair at that ε (or the given D) — the D every candidate then uses.
      top = problem_.reduction->cover_epsilon.value_or(high);
      sized.reduction->cover_epsilon = top;
    }
    sized.layers.assign(static_cast<size_t>(max_layers_), LayerSpec{});
    for (int i = 0; i < max_layers_; ++i) sized.layers[static_cast<size_t>(i)].epsilon = top / (i + 1);
    prepare_base(sized);
    if (reduced && !box_shape() && problem_.interface.feedback == FeedbackMode::optimised) {
      // The optimised ellipsoid: K and D fixed once on the reduced grid (fix_optimised_gain), then
      // the synthesis prepared again with them given, so that R_r's cover is sized with that D.
      fix_optimised_gain(std::min(top, high));
      sized.interface.feedback = FeedbackMode::given;
      sized.interface.K = result_.K;
      sized.D = base_.model.frame * D_ * base_.model.frame.transpose();
      prepare_base(sized);
    }
    const Eigen::MatrixXd vertices = deviation_vertices(system_.cell_widths);
    auto deviation_norm = [&](const Eigen::MatrixXd& D) {
      double m = 0.0;
      for (Eigen::Index v = 0; v < vertices.cols(); ++v)
        m = std::max(m, std::sqrt(vertices.col(v).dot(D * vertices.col(v))));
      return m;
    };
    if (reduced) {
      D_ = base_.similarity.D;
      w_ = base_.similarity.box;
      result_.D_computed = !problem_.D && !box_shape();
      // The composed precision ε_r + ε_i must fit in a region, and ε_1 ≤ cover_epsilon.
      epsilon_reduction_ = base_.reduction->relation.epsilon;
      high = std::min(top, composed_high(high));
      if (options_.synthesis.progress)
        std::fprintf(stderr, "mlsr tune: reduction quantified once for grid layers up to ε = %.4g: ε_r = %.6g, δ_r = %.3g\n",
                     top, epsilon_reduction_, base_.reduction->relation.delta);
    } else {
      fix_relation(high);
    }
    // ε_low: just above the deviation set's D-radius, or for a box the largest ratio g_k / (2 w_k)
    // (below it no relation is invariant).
    const double low = box_shape() ? 1.02 * (system_.cell_widths.array() / (2.0 * w_.array())).maxCoeff()
                                   : 1.02 * deviation_norm(D_);
    if (reduced && !(high > low)) {
      result_.epsilon_low = low;
      result_.epsilon_high = high;
      std::ostringstream m;
      m << problem_.source_path << ": [layers_auto] has no ε range: the smallest invariant grid layer needs ε > "
        << format(low) << " but the regions leave at most " << format(high)
        << (reduced ? " after the reduction's ε_r = " + format(epsilon_reduction_) : std::string())
        << "; expected a finer grid (smaller cells) or larger regions"
        << (reduced ? ", or a reduction with a smaller ε_r (reduction.cover_epsilon, truncation, projection)" : "");
      throw Error(m.str());
    }
    result_.epsilon_low = std::min(low, high);
    result_.epsilon_high = high;
    if (box_shape()) {
      fix_box();
    } else {
      result_.D = base_.model.frame * D_ * base_.model.frame.transpose();
      base_.problem.D = result_.D;
      base_.grid_problem.D = result_.D;
      system_.D = D_;
    }
    if (options_.synthesis.progress)
      std::fprintf(stderr, "mlsr tune: prepared the abstraction (%s) in %.2f s; ε range [%.4g, %.4g]\n",
                   abstraction_method_name(base_.choice.method), elapsed(), result_.epsilon_low,
                   result_.epsilon_high);
    if (elapsed() > budget_)
      throw Error(problem_.source_path + ": key 'layers_auto.budget_seconds': " + format(budget_) +
                  " s is too small: preparing the abstraction alone took " + format(elapsed()) +
                  " s; expected a budget of at least a few times that");
  }

  // base_: the synthesis prepared for `sized` (abstraction, R_r), its layers cleared; system_ its
  // grid relation's input.
  void prepare_base(const Problem& sized) {
    base_ = prepare_synthesis(sized, options_.synthesis);
    for (Problem* p : {&base_.problem, &base_.grid_problem}) {
      p->layers.clear();
      p->layers_auto.reset();
      p->abstraction_method = base_.choice.method;
    }
    system_ = similarity_input(base_.grid_problem, base_.model, base_.grid, base_.choice.method);
  }

  bool box_shape() const { return problem_.similarity_shape == RelationShape::box; }
  // The default relation (ellipsoid, u = û): pairs from the cache below. Otherwise (a box, or an
  // interface) every ε list is quantified by quantify_layers itself (layers_of).
  bool default_relation() const { return !box_shape() && problem_.interface.feedback == FeedbackMode::none; }

  // The relation every candidate uses, without a reduction: a box's w (box_widths: the given
  // box, or the default one, which does not depend on ε; of the closed loop with a given K, as
  // quantify_with_interface), or D (the problem's, or SPEC §5's from layer 1's self-pair at the
  // coarse end of the range; of the closed loop with a given K). ε_high for a box: the output box
  // ε (|C| w)_k must fit a region on every output axis.
  void fix_relation(double& high) {
    SimilarityInput relation = system_;
    if (relation.feedback == FeedbackMode::given) relation.A = system_.A + system_.B * system_.K;
    relation.feedback = FeedbackMode::none;
    if (box_shape()) {
      w_ = box_widths(relation);
      high = composed_high(high);
    } else if (problem_.interface.feedback == FeedbackMode::optimised) {
      fix_optimised_gain(high);
    } else if (problem_.D) {
      D_ = base_.model.frame.transpose() * *problem_.D * base_.model.frame;
    } else {
      try {
        D_ = compute_weighting_matrix(relation, high);
      } catch (const Error& e) {
        if (e.kind() != ErrorKind::bad_input) throw;
        D_ = compute_weighting_matrix(relation, 2.0 * high);
      }
      result_.D_computed = true;
    }
  }

  // feedback "optimised" with the ellipsoid: K and D come from layer 1's ε (the invariant ellipsoid
  // scaled to it, similarity_interface.hpp), so they are computed once and every candidate uses
  // them as a given K with a given D; the tuned problem states feedback = "given", K and D (which
  // reproduce that relation; "optimised" would recompute K and D from its ε_1). They are computed
  // at an ε below the invariant ellipsoid's output radius ρ* (half the deviation set's largest
  // output, ≤ ρ*): there D is scaled to C'C ⪯ D tightly, D = ρ*² X⁻¹, the same for every ε ≤ ρ*,
  // so ρ* S is the invariant ellipsoid; finer layers are coupled (δ > 0), coarser ones exceed the
  // margin (δ = 1).
  void fix_optimised_gain(double high) {
    const Eigen::MatrixXd vertices = deviation_vertices(system_.cell_widths);
    const double probe = 0.5 * (system_.C * vertices).colwise().norm().maxCoeff();
    SimilarityInput at_probe = system_;
    at_probe.epsilon = {probe > 0.0 ? std::min(probe, high) : high};
    adopt_fixed_gain(quantify_layers(at_probe), at_probe.epsilon.front());
  }

  // Every candidate then uses s's layer-1 gain as a given K with s's D.
  void adopt_fixed_gain(const LayerSimilarity& s, double at_epsilon) {
    if (s.K.empty() || s.K[0].empty() || s.K[0][0].size() == 0 || s.D.size() == 0)
      throw Error(problem_.source_path + ": key 'interface.feedback': \"optimised\" with the ellipsoid found no gain at "
                  "ε = " + format(at_epsilon) + " (layer 1's self-pair); expected a larger interface.margin, "
                  "feedback = \"given\" with K, or [similarity] shape = \"box\"");
    D_ = s.D;
    system_.feedback = FeedbackMode::given;
    system_.K = s.K[0][0];
    const Eigen::MatrixXd K_state = system_.K * base_.model.frame.transpose();
    for (Problem* p : {&base_.problem, &base_.grid_problem}) {
      p->interface.feedback = FeedbackMode::given;
      p->interface.K = K_state;
    }
    result_.D_computed = true;
    result_.gain_fixed = true;
    result_.K = K_state;
    if (options_.synthesis.progress)
      std::fprintf(stderr, "mlsr tune: interface gain and D fixed once at ε = %.4g (feedback \"optimised\", ellipsoid)\n",
                   at_epsilon);
  }

  // A box's w is the same for every candidate; a computed one is written into the tuned problem
  // (similarity.box, state frame = grid frame only, and not with a reduction, whose x_r box the
  // parser cannot check against C_r: otherwise it is recomputed, the same way).
  void fix_box() {
    result_.box = w_;
    if (!problem_.similarity_box && !problem_.reduction && base_.model.frame.isIdentity(0.0)) {
      result_.box_computed = true;
      base_.problem.similarity_box = w_;
      base_.grid_problem.similarity_box = w_;
    }
  }

  // The grid layer's output set C(ε S) on output `axis` per unit ε: 1 for an ellipsoid (a ball),
  // (|C| w)_axis for a box.
  double label_radius(Eigen::Index axis) const {
    return box_shape() ? (base_.model.C.cwiseAbs() * w_)(axis) : 1.0;
  }

  // Box or interface: the layers' similarity from the synthesis's own quantifier
  // (quantify_layers on similarity_input of the grid problem), once per ε list.
  const LayerSimilarity& layers_of(const std::vector<double>& epsilon) {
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

  // R_r's part of the composed output set on output `axis` (composed_output_set, SPEC §12/§15):
  // ε_r for an ellipsoid (a ball), ε_r Σ_l |C_kl| w_l for a box; 0 without a reduction.
  double reduction_radius(Eigen::Index axis) const {
    if (!base_.reduction || base_.reduction->relation.shape != RelationShape::box) return epsilon_reduction_;
    const ReducedRelation& rel = base_.reduction->relation;
    return output_set(rel.error_set(), base_.reduction->model.C, rel.epsilon).radii(axis);
  }

  // ε_high with R_r: the largest grid-layer ε whose composed output set fits in a region — per
  // output axis half the region's side less R_r's radius there, the smallest axis, the best region
  // (`high` − ε_r for an ellipsoid R_r, whose radius is the same on every axis).
  // A box grid layer divides each axis by its radius per unit ε (label_radius).
  double composed_high(double high) const {
    const bool box_reduction = base_.reduction && base_.reduction->relation.shape == RelationShape::box;
    if ((!box_reduction && !box_shape()) || problem_.regions.empty()) return high - epsilon_reduction_;
    double best = -std::numeric_limits<double>::infinity();
    for (const Region& r : problem_.regions) {
      double smallest = std::numeric_limits<double>::infinity();
      for (Eigen::Index k = 0; k < r.box.lower.size(); ++k)
        smallest = std::min(smallest, (0.5 * (r.box.upper(k) - r.box.lower(k)) - reduction_radius(k)) / label_radius(k));
      best = std::max(best, smallest);
    }
    return best;
  }

  const PairSimilarity& pair(double from, double to) {
    auto key = std::make_pair(from, to);
    auto it = pairs_.find(key);
    if (it == pairs_.end()) it = pairs_.emplace(key, quantify_pair(system_, D_, from, to)).first;
    return it->second;
  }

  // The ε just below the distances from cell centres' outputs to the region
  // faces (along each output axis), within [lo, hi]: there an ε-ball stops
  // crossing a boundary, so the ε-labels of a whole row of cells get sharper
  // and the bound jumps. At most `count` of them, evenly picked, coarse first.
  std::vector<double> label_breakpoints(double lo, double hi, int count) {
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

  void sweep() {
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
      s.D = D_;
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

  // Box or interface: a single layer's self-pair, as quantify_layers gives it (its first warning
  // says why it is infeasible; a refusal of the quantifier is an infeasible point).
  PairSimilarity self_pair_of(double epsilon) {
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

  double objective_of(const PolicyTable& t, double& at_x0, double& mean) const {
    at_x0 = std::numeric_limits<double>::quiet_NaN();
    if (problem_.initial_state) at_x0 = initial_decision(t, *problem_.initial_state).lower_bound;
    double sum = 0.0;
    std::int64_t count = 0;
    for (size_t c = 0; c < t.initial_lower_bound.size(); ++c)
      if (t.inside[c]) {
        sum += t.initial_lower_bound[c];
        ++count;
      }
    mean = count ? sum / static_cast<double>(count) : 0.0;
    return problem_.layers_auto->objective == LayerObjective::mean ? mean : at_x0;
  }

  static std::vector<LayerSpec> specs(const Candidate& c) {
    std::vector<LayerSpec> layers;
    for (size_t i = 0; i < c.epsilon.size(); ++i) {
      LayerSpec l;
      l.epsilon = c.epsilon[i];
      l.cover = c.cover[i];
      layers.push_back(l);
    }
    return layers;
  }

  // One real configuration: its δ from the pair cache, its DP on the shared
  // abstraction. Returns the objective, or nothing when it was refused.
  std::optional<double> evaluate(const Candidate& c, const std::string& stage, bool full = false) {
    // A configuration already evaluated the same way is not run again.
    const std::string key = candidate_key(c, !full && ranking_iterations_ > 0);
    if (stage != "cover" && stage != "final") {
      if (auto it = seen_.find(key); it != seen_.end()) return it->second;
    }
    const auto o = evaluate_new(c, stage, full);
    seen_[key] = o;
    return o;
  }

  static std::string candidate_key(const Candidate& c, bool ranking) {
    std::ostringstream k;
    k.precision(17);
    k << ranking;
    for (size_t i = 0; i < c.epsilon.size(); ++i) {
      k << "|" << c.epsilon[i];
      if (c.cover[i]) k << ":" << c.cover[i]->lower.transpose() << ":" << c.cover[i]->upper.transpose();
    }
    return k.str();
  }

  std::optional<double> evaluate_new(const Candidate& c, const std::string& stage, bool full) {
    const auto t = Clock::now();
    EvaluatedConfiguration e;
    e.index = static_cast<int>(configurations().size());
    e.stage = stage;
    e.epsilon = c.epsilon;
    e.cover = c.cover;
    e.bound_at_initial_state = std::numeric_limits<double>::quiet_NaN();
    LayerSimilarity similarity;
    if (default_relation()) {
      SimilarityInput in = system_;
      in.epsilon = c.epsilon;
      similarity = assemble_layers(in, D_, [&](double a, double b) { return pair(a, b); });
    } else {
      try {
        similarity = layers_of(c.epsilon);
      } catch (const Error& error) {
        if (error.kind() != ErrorKind::bad_input) throw;
        e.failure = error.what();
        e.delta = Eigen::MatrixXd::Ones(static_cast<Eigen::Index>(c.epsilon.size()), static_cast<Eigen::Index>(c.epsilon.size()));
        e.seconds = std::chrono::duration<double>(Clock::now() - t).count();
        result_.configurations.push_back(e);
        return std::nullopt;
      }
    }
    e.delta = similarity.delta;
    for (Eigen::Index i = 0; i < e.delta.rows(); ++i)
      if (!(e.delta(i, i) < 1.0)) {
        e.failure = "LMI infeasible for pair (" + std::to_string(i + 1) + ", " + std::to_string(i + 1) + ")";
        e.seconds = std::chrono::duration<double>(Clock::now() - t).count();
        result_.configurations.push_back(e);
        return std::nullopt;
      }
    SynthesisOptions so = options_.synthesis;
    so.progress = false;
    so.upper_bound = stage == "final";  // candidates need no gap: up to 32 sweeps saved each
    e.ranking = !full && ranking_iterations_ > 0;
    base_.grid_problem.synthesis_tolerance =
        e.ranking ? std::max(problem_.synthesis_tolerance, ranking_tolerance) : problem_.synthesis_tolerance;
    e.max_iterations = problem_sweep_limit();
    const std::int64_t cap = stage == "final" ? final_cap_ : candidate_cap(c.epsilon.size());
    if (cap > 0 && cap < e.max_iterations) {
      e.max_iterations = cap;
      e.capped = true;
    }
    so.max_iterations = e.max_iterations;
    try {
      synthesize_layers(base_, specs(c), so, &similarity);
    } catch (const Error& error) {
      if (error.kind() != ErrorKind::bad_input) throw;
      e.failure = error.what();
      e.seconds = std::chrono::duration<double>(Clock::now() - t).count();
      result_.configurations.push_back(e);
      return std::nullopt;
    }
    const PolicyTable table = make_policy_table(base_);
    e.evaluated = true;
    e.iterations = base_.dp.iterations;
    e.converged = base_.dp.converged;
    if (e.capped && !e.converged && e.failure.empty())
      e.failure = "DP capped at " + std::to_string(e.max_iterations) + " sweeps by the budget (a valid, lower bound)";
    dp_seconds_ += base_.seconds.dp;
    dp_sweep_layers_ += static_cast<double>(std::max<std::int64_t>(1, base_.dp.sweeps())) * static_cast<double>(c.epsilon.size());
    e.objective = objective_of(table, e.bound_at_initial_state, e.mean_bound);
    if (!(e.objective > 0.0)) e.failure = "DP bound 0";
    sweeps_done_[candidate_key(c, e.ranking)] = e.iterations;
    e.seconds = std::chrono::duration<double>(Clock::now() - t).count();
    if (!e.ranking) full_evaluation_ = std::max(full_evaluation_, e.seconds);
    if (!e.ranking && !full) {
      typical_evaluation_ = std::max(typical_evaluation_, e.seconds);
      if (!ranking_disabled_ && ranking_iterations_ == 0 && e.seconds > budget_ / ranking_budget_fraction &&
          base_.dp.iterations > 20)
        ranking_iterations_ = 1;  // on: ranking DPs stop at ranking_tolerance
    } else if (e.ranking) {
      typical_evaluation_ = e.seconds;
    }
    if (options_.synthesis.progress)
      std::fprintf(stderr, "mlsr tune: [%d] %s ε = %s: objective %.6f (%lld sweeps%s, %.2f s)%s%s\n", e.index,
                   stage.c_str(), epsilon_list(c.epsilon).c_str(), e.objective,
                   static_cast<long long>(e.iterations), e.ranking ? ", ranking" : "", e.seconds,
                   e.failure.empty() ? "" : ": ", e.failure.c_str());
    if (dp_evaluations_++ == 0 && elapsed() > budget_)
      throw Error(problem_.source_path + ": key 'layers_auto.budget_seconds': " + format(budget_) +
                  " s is too small to evaluate one configuration: preparing and evaluating the first took " +
                  format(elapsed()) + " s; expected a budget of at least a few times that");
    result_.configurations.push_back(e);
    // A full evaluation better than every earlier one is kept for the final (ties keep the first).
    if (!e.ranking && stage != "final" && e.objective > 0.0 &&
        (!kept_ || e.objective > configurations()[static_cast<size_t>(kept_->configuration)].objective))
      kept_ = keep_outcome(base_, c, e.index);
    return e.objective;
  }

  std::int64_t problem_sweep_limit() const {
    return options_.synthesis.max_iterations > 0 ? options_.synthesis.max_iterations : base_.problem.max_iterations;
  }

  // The sweeps of a DP with `layers` layers that fit in `seconds`, at the seconds per sweep and
  // layer measured on the DPs so far (at least min_capped_sweeps; 0: nothing measured yet, no cap).
  std::int64_t affordable_sweeps(std::size_t layers, double seconds) const {
    if (!(dp_sweep_layers_ > 0.0) || !(dp_seconds_ > 0.0)) return 0;
    const double seconds_per_sweep = dp_seconds_ / dp_sweep_layers_ * static_cast<double>(layers);
    return std::max(min_capped_sweeps, static_cast<std::int64_t>(std::floor(seconds / seconds_per_sweep)));
  }

  // The sweeps a candidate may run: its share of the time left after the final's reserve.
  std::int64_t candidate_cap(std::size_t layers) const {
    if (options_.candidate_sweep_cap > 0) return options_.candidate_sweep_cap;
    const double left = std::min(budget_, stage_budget_) - elapsed() - std::max(typical_evaluation_, full_evaluation_);
    return affordable_sweeps(layers, std::min(candidate_budget_share * budget_, left));
  }

  // The candidates for a further layer: first, for each ratio of add_ratios and each present
  // layer, the feasible ε nearest to ε_k · ratio (in log distance); then the rest in spread order.
  static std::vector<double> add_order(const std::vector<double>& feasible, const std::vector<double>& present) {
    std::vector<double> out;
    auto push = [&](double e) {
      if (std::find(out.begin(), out.end(), e) == out.end() &&
          std::find(present.begin(), present.end(), e) == present.end())
        out.push_back(e);
    };
    for (double ratio : add_ratios)
      for (double layer : present) {
        double nearest = 0.0, distance = std::numeric_limits<double>::infinity();
        for (double e : feasible)
          if (std::find(present.begin(), present.end(), e) == present.end() &&
              std::abs(std::log(e / (layer * ratio))) < distance) {
            distance = std::abs(std::log(e / (layer * ratio)));
            nearest = e;
          }
        if (nearest > 0.0) push(nearest);
      }
    for (double e : feasible) push(e);
    return out;
  }

  static Candidate insert_layer(const Candidate& c, double epsilon) {
    Candidate out = c;
    const auto at = std::find_if(out.epsilon.begin(), out.epsilon.end(), [&](double e) { return e < epsilon; });
    const auto k = at - out.epsilon.begin();
    out.epsilon.insert(at, epsilon);
    out.cover.insert(out.cover.begin() + k, std::nullopt);
    return out;
  }

  // Layer k of `best` moved to `epsilon`, evaluated when it keeps ε_1 > … > ε_N and
  // ε_low ≤ ε ≤ ε_high; kept (true) when it improves the objective.
  bool try_refined_layer(Candidate& best, double& best_objective, size_t k, double epsilon) {
    if (epsilon < result_.epsilon_low || epsilon > result_.epsilon_high) return false;
    if (k > 0 && !(epsilon < best.epsilon[k - 1])) return false;
    if (k + 1 < best.epsilon.size() && !(epsilon > best.epsilon[k + 1])) return false;
    Candidate c = best;
    c.epsilon[k] = epsilon;
    const auto o = evaluate(c, "refine");
    if (!(o && *o > best_objective + 1e-12)) return false;
    best_objective = *o;
    best = c;
    return true;
  }

  // Coordinate search on log ε: try ε_k·(1 ± h), keep improvements, halve h.
  void refine(Candidate& best, double& best_objective) {
    const int points = std::max(2, options_.sweep_points);
    double h = 0.5 * (std::pow(result_.epsilon_high / result_.epsilon_low, 1.0 / (points - 1)) - 1.0);
    // First the label breakpoints next to each ε (where the bound jumps): a hill-climb that
    // moves a layer to the next breakpoint above or below while that improves the objective.
    for (size_t k = 0; k < best.epsilon.size(); ++k) {
      for (bool moved = true; moved;) {
        moved = false;
        const auto below = std::find_if(breakpoints_.begin(), breakpoints_.end(), [&](double b) { return b < best.epsilon[k] * (1.0 - 1e-9); });
        const auto above = std::find_if(breakpoints_.rbegin(), breakpoints_.rend(), [&](double b) { return b > best.epsilon[k] * (1.0 + 1e-9); });
        std::vector<double> tries;
        if (below != breakpoints_.end()) tries.push_back(*below);
        if (above != breakpoints_.rend()) tries.push_back(*above);
        for (double epsilon : tries) {
          if (budget_left_for_one() <= 0) return;
          if (try_refined_layer(best, best_objective, k, epsilon)) {
            moved = true;
            break;
          }
        }
      }
    }
    while (h >= refine_min_step) {
      bool improved = false;
      for (size_t k = 0; k < best.epsilon.size(); ++k) {
        for (double sign : {+1.0, -1.0}) {
          if (budget_left_for_one() <= 0) return;
          if (try_refined_layer(best, best_objective, k, best.epsilon[k] * (1.0 + sign * h))) {
            improved = true;
            break;
          }
        }
      }
      if (!improved) h *= 0.5;
    }
  }

  // For each finer layer k ≥ 2 of the best configuration: the cells where its
  // value exceeds every coarser layer's (for some active DFA state) — where
  // it pays off — as a box (bounding box of their centres, state frame).
  // Needs the best configuration's DP in base_.
  std::optional<Box> payoff_cover(int k) const {
    const RobustDpResult& dp = base_.dp;
    const Eigen::MatrixXd centers = base_.grid.centers();
    const int n = base_.grid.dim();
    Eigen::VectorXd lo = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
    Eigen::VectorXd hi = -lo;
    bool any = false;
    for (std::int64_t cell = 0; cell < dp.num_cells; ++cell) {
      bool pays = false;
      for (int q = 0; q < dp.num_states && !pays; ++q) {
        if (!base_.layers.present(k, cell, q)) continue;
        double coarser = 0.0;
        for (int i = 0; i < k; ++i)
          if (base_.layers.present(i, cell, q)) coarser = std::max(coarser, dp.value[static_cast<size_t>(dp.index(i, q, cell))]);
        pays = dp.value[static_cast<size_t>(dp.index(k, q, cell))] > coarser + 1e-9;
      }
      if (!pays) continue;
      const Eigen::VectorXd x = base_.model.to_state_frame(centers.row(cell).transpose());
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
      any = true;
    }
    if (!any) return std::nullopt;
    const double pad = 0.25 * base_.grid.widths.minCoeff();
    return Box{lo.array() - pad, hi.array() + pad};
  }

  void choose_covers(Candidate& best, double& best_objective) {
    if (best.epsilon.size() < 2 || budget_left_for_one() <= 0) return;
    // Re-run the best (full covers) to have its DP at hand (it is not kept between evaluations).
    const auto o = evaluate(best, "cover");
    if (!o) return;
    best_objective = std::max(best_objective, *o);
    std::vector<std::optional<Box>> covers(best.epsilon.size());
    for (size_t k = 1; k < best.epsilon.size(); ++k) covers[k] = payoff_cover(static_cast<int>(k));
    for (size_t k = 1; k < best.epsilon.size(); ++k) {
      if (!covers[k] || budget_left_for_one() <= 0) continue;
      Candidate c = best;
      c.cover[k] = covers[k];
      const auto value = evaluate(c, "cover");
      if (value && *value >= best_objective - cover_tolerance) {
        best = c;
        best_objective = std::max(best_objective, *value);
      }
    }
  }

  // The kept full evaluation becomes the final as it is: its DP goes back into base_, and a
  // `final` row that points to it (`reused`) is added. Returns its candidate.
  Candidate take_kept() {
    EvaluatedConfiguration e = configurations()[static_cast<size_t>(kept_->configuration)];
    e.reused = e.index;
    e.index = static_cast<int>(configurations().size());
    e.stage = "final";
    e.seconds = 0.0;
    Candidate c = kept_->candidate;
    restore_outcome(base_, std::move(*kept_));
    kept_.reset();
    result_.configurations.push_back(e);
    return c;
  }

  // The winner's synthesis with the problem's full settings: the synthesis `mlsr synth`
  // reproduces from the written problem. With the budget spent, a winner evaluated with the final's settings is taken as it was
  // (the same deterministic DP; only the interval check's gap is missing). Otherwise the final
  // runs with the winner's own sweep cap (at least the sweeps its evaluation ran, so that it
  // reaches the objective that won), raised to what the time left affords.
  void finish(Candidate best) {
    const std::string key = candidate_key(best, false);
    base_.grid_problem.synthesis_tolerance = problem_.synthesis_tolerance;
    const bool kept_is_best = kept_ && candidate_key(kept_->candidate, false) == key;
    if (kept_is_best &&
        (options_.always_reuse_final || budget_ - elapsed() < final_rerun_margin * configurations()[static_cast<size_t>(kept_->configuration)].seconds)) {
      take_kept();
      if (options_.synthesis.progress)
        std::fprintf(stderr, "mlsr tune: [%d] final: evaluation [%d] ran with the final's settings and is taken as it is (no re-run: no gap)\n",
                     configurations().back().index, configurations().back().reused);
    } else {
      final_cap_ = options_.candidate_sweep_cap;
      if (final_cap_ == 0) {
        final_cap_ = affordable_sweeps(best.epsilon.size(), budget_ - elapsed());
        for (bool ranked : {false, true})
          if (auto it = sweeps_done_.find(candidate_key(best, ranked)); it != sweeps_done_.end() && final_cap_ > 0)
            final_cap_ = std::max(final_cap_, it->second);
      }
      if (options_.final_sweep_cap > 0) final_cap_ = options_.final_sweep_cap;
      const auto final_objective = evaluate(best, "final", true);
      if (!final_objective) no_feasible_configuration();
      // The winner was ranked by cheap DPs; its final (possibly capped by the budget) can end
      // below a full evaluation of another configuration done earlier. The search returns the
      // best bound it has: that evaluation, taken as it is (its DP is kept), like the reuse above.
      if (kept_ && !kept_is_best &&
          configurations()[static_cast<size_t>(kept_->configuration)].objective > *final_objective) {
        best = take_kept();
        const EvaluatedConfiguration& e = configurations().back();
        if (options_.synthesis.progress)
          std::fprintf(stderr, "mlsr tune: [%d] final: evaluation [%d] (objective %.6f) beats the ranked winner's final %.6f and is taken as it is\n",
                       e.index, e.reused, e.objective, *final_objective);
      }
    }
    const EvaluatedConfiguration& taken = configurations().back();
    const std::int64_t sweep_limit = taken.capped && !taken.converged ? taken.max_iterations : problem_sweep_limit();
    result_.winner = static_cast<int>(configurations().size()) - 1;
    result_.problem = base_.problem;
    result_.problem.layers = specs(best);
    result_.problem.layers_auto.reset();
    // A capped final is reproduced by `mlsr synth` only with the same cap: it is written.
    result_.problem.max_iterations = sweep_limit;
    base_.problem = result_.problem;
    result_.synthesis = std::move(base_);
    result_.seconds = elapsed();
    result_.budget_exhausted = budget_left_for_one() <= 0;
    // The policy file records the problem that reproduces it: the written one.
    result_.problem.source_text = tuned_problem_text(problem_, result_);
    result_.synthesis.problem.source_text = result_.problem.source_text;
  }

  [[noreturn]] void no_feasible_configuration() const {
    std::ostringstream m;
    m << problem_.source_path << ": [layers_auto] found no feasible configuration on ε ∈ ["
      << format(result_.epsilon_low) << ", " << format(result_.epsilon_high) << "] (D "
      << (result_.D_computed ? "computed" : "given") << "):";
    if (configurations().empty()) m << " nothing could be evaluated within layers_auto.budget_seconds = " << format(budget_);
    for (const auto& c : configurations())
      m << "\n  ε = " << epsilon_list(c.epsilon) << ": " << (c.failure.empty() ? "bound " + format(c.objective) : c.failure);
    m << "\nexpected a finer grid (smaller cells: a smaller deviation set), larger regions, or a larger budget";
    throw Error(m.str());
  }

  const Problem& problem_;
  LayerSearchOptions options_;
  Clock::time_point start_;
  double budget_ = 0.0, stage_budget_ = 0.0;
  int max_layers_ = 2;
  Synthesis base_;
  SimilarityInput system_;
  Eigen::MatrixXd D_;
  Eigen::VectorXd w_;  // a box relation's half-widths (grid frame), the same for every candidate
  std::map<std::vector<double>, LayerSimilarity> layer_sets_;  // box or interface: per ε list
  double epsilon_reduction_ = 0.0;  // ε_r of the problem's reduction (0 without one)
  std::map<std::pair<double, double>, PairSimilarity> pairs_;
  double typical_evaluation_ = 0.0;  // the latest ranking evaluation, or the slowest full one
  double full_evaluation_ = 0.0;     // the slowest full evaluation (what the final re-synthesis costs)
  double dp_seconds_ = 0.0, dp_sweep_layers_ = 0.0;  // all DPs so far: seconds, and sweeps × layers
  std::int64_t final_cap_ = 0;       // the final's sweep cap (0: the problem's limit)
  std::optional<Outcome> kept_;      // the best full evaluation's DP (ties keep the first)
  std::map<std::string, std::int64_t> sweeps_done_;  // phase-1 sweeps per candidate_key
  std::int64_t ranking_iterations_ = 0;
  int dp_evaluations_ = 0;
  bool ranking_disabled_ = false;
  std::map<std::string, std::optional<double>> seen_;
  std::vector<double> breakpoints_;  // all label breakpoints in the ε range, decreasing
  LayerSearchResult result_;
};

toml::array to_toml(const Eigen::VectorXd& v) {
  toml::array a;
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

toml::array to_toml(const Eigen::MatrixXd& m) {
  toml::array rows;
  for (Eigen::Index r = 0; r < m.rows(); ++r) rows.push_back(to_toml(Eigen::VectorXd(m.row(r).transpose())));
  return rows;
}

}  // namespace

LayerSearchResult search_layers(const Problem& problem, const LayerSearchOptions& options) {
  if (!problem.layers_auto)
    throw Error(problem.source_path + ": the layer search needs [layers_auto]; the problem lists [[layers]] itself");
  Search search(problem, options);
  return search.run();
}

std::string tuned_problem_text(const Problem& input, const LayerSearchResult& result) {
  toml::table root = toml::parse(input.source_text, input.source_path);
  root.erase("layers_auto");
  toml::array layers;
  for (const LayerSpec& l : result.problem.layers) {
    toml::table t;
    t.insert("epsilon", l.epsilon);
    if (l.cover) {
      toml::table cover;
      cover.insert("lower", to_toml(l.cover->lower));
      cover.insert("upper", to_toml(l.cover->upper));
      t.insert("cover", cover);
    }
    layers.push_back(t);
  }
  root.insert_or_assign("layers", layers);
  if (!root.contains("similarity")) root.insert("similarity", toml::table{});
  // The relation every candidate used: D for an ellipsoid; a computed box's w (shape, feedback,
  // margin and K are the input's own keys, kept as they are).
  if (result.problem.similarity_shape == RelationShape::ellipsoid)
    root["similarity"].as_table()->insert_or_assign("D", to_toml(result.D));
  else if (result.box_computed)
    root["similarity"].as_table()->insert_or_assign("box", to_toml(result.box));
  if (!root.contains("abstraction")) root.insert("abstraction", toml::table{});
  root["abstraction"].as_table()->insert_or_assign("method", std::string(abstraction_method_name(result.problem.abstraction_method)));
  if (result.problem.max_iterations != input.max_iterations) {
    if (!root.contains("synthesis")) root.insert("synthesis", toml::table{});
    root["synthesis"].as_table()->insert_or_assign("max_iterations", result.problem.max_iterations);
  }
  if (result.gain_fixed) {  // the optimised ellipsoid's gain, fixed once: stated as given
    root["interface"].as_table()->insert_or_assign("feedback", std::string("given"));
    root["interface"].as_table()->insert_or_assign("K", to_toml(result.K));
  }
  if (result.problem.reduction && result.problem.reduction->cover_epsilon)
    root["reduction"].as_table()->insert_or_assign("cover_epsilon", *result.problem.reduction->cover_epsilon);
  std::ostringstream out;
  out << "# Written by `mlsr tune` from " << input.source_path << ": the layers chosen by [layers_auto]\n"
      << "# (objective " << result.objective_name << ", " << result.configurations.size()
      << " configurations evaluated in " << format(result.seconds) << " s). `mlsr synth` on this file\n"
      << "# reproduces the bound without the search.\n";
  out << toml::toml_formatter(root, toml::toml_formatter::default_flags & ~toml::format_flags::allow_literal_strings);
  out << "\n";
  return out.str();
}

}  // namespace mlsr
