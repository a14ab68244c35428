// search_layers: the stages of the layer search in their order. See layer_search.hpp and
// docs/tuning.md; the stages are search_relation.cpp (ε range, fixed relation),
// epsilon_curve.cpp (the ε–δ curve), candidates.cpp, evaluation.cpp, refinement.cpp,
// covers.cpp and final_synthesis.cpp (the winner's synthesis and the written problem).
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
#include <optional>

#include "common/core/error.hpp"
#include "synth/search/candidates.hpp"
#include "synth/search/curve_score.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/search_text.hpp"

namespace mlsr {
namespace layer_search {
namespace {

// "auto" adds a further layer only when it raises the objective by at least this.
constexpr double auto_layer_gain = 1e-3;

// The best-scored point of the curve first (curve_score.hpp: (1 − δ)^T κ), the others in their
// spread order, so that a budget that affords few single layers has the most promising one (on
// bas4d's box: the smallest ε with δ = 0, which the spread order reached only after the ends).
void best_scored_first(const Problem& problem, const std::vector<SweepPoint>& curve, const Eigen::VectorXd& radii,
                       std::vector<double>& order) {
  const int steps = score_steps(problem);
  double top_score = -1.0;
  auto top = order.end();
  for (const SweepPoint& p : curve)
    if (p.feasible) {
      const double score = curve_point_score(problem, p.epsilon, p.delta, radii, steps);
      if (score > top_score) {
        top_score = score;
        top = std::find(order.begin(), order.end(), p.epsilon);
      }
    }
  if (top != order.end()) std::rotate(order.begin(), top, top + 1);
}

}  // namespace

void Search::screen() {
  prepare();
  sweep();
  screened_ = true;
}

void Search::restart(const LayerSearchOptions& options, double budget) {
  options_ = options;
  start_ = Clock::now();
  budget_ = stage_budget_ = budget;
  result_.budget_seconds = budget;
}

Eigen::VectorXd Search::output_radii() const {
  Eigen::VectorXd r(base_.model.C.rows());
  for (Eigen::Index k = 0; k < r.size(); ++k) r(k) = label_radius(k);
  return r;
}

LayerSearchResult Search::run() {
  if (!screened_) screen();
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
  best_scored_first(problem_, result_.sweep, output_radii(), feasible);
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
  // Every single layer certified below an earlier variant's bound (options.stop_below): this
  // variant is left there (variant_search.hpp), without its later stages and final.
  for (const EvaluatedConfiguration& e : configurations())
    if (e.stage == "single" && e.evaluated && !e.ranking && !e.stopped_early)
      result_.best_single = std::max(result_.best_single, e.objective);
  const bool stopped = !kept_ && std::any_of(configurations().begin(), configurations().end(),
                                             [](const EvaluatedConfiguration& e) { return e.stopped_early; });
  // Below an earlier variant's best single layer, like for like (full DPs): left there too.
  const bool lost = options_.abandon_below_single > 0.0 && best && ranking_iterations_ == 0 &&
                    best_objective < options_.abandon_below_single - 1e-9;
  if (stopped || lost) {
    result_.abandoned = true;
    result_.abandoned_reason =
        stopped ? "every single layer's certified upper bound is below the best bound " + format(options_.stop_below)
                : "its best single layer " + format(best_objective) + " is below an earlier variant's best single layer " +
                      format(options_.abandon_below_single) + " (a heuristic: its added layers are not tried)";
    result_.seconds = elapsed();
    return std::move(result_);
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

}  // namespace layer_search

LayerSearchResult search_layers(const Problem& problem, const LayerSearchOptions& options) {
  if (!problem.layers_auto)
    throw Error(problem.source_path + ": the layer search needs [layers_auto]; the problem lists [[layers]] itself");
  layer_search::Search search(problem, options);
  return search.run();
}

}  // namespace mlsr
