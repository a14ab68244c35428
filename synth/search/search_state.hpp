// The layer search's state (layer_search.hpp), shared by its stages, one file each:
//   search_relation.cpp  prepare: the abstraction once, the relation fixed once, the ε range;
//   epsilon_curve.cpp    sweep: the ε–δ curve and label breakpoints; the δ caches;
//   evaluation.cpp       evaluate: one candidate's δ, DP and objective; the sweep caps;
//   early_stop.cpp       the probe DP whose certified upper bound drops a candidate that cannot win;
//   refinement.cpp       refine: each ε moved while the objective improves;
//   covers.cpp           choose_covers: the finer layers' covers;
//   final_synthesis.cpp  finish: the winner's synthesis and the written problem;
//   layer_search.cpp     run: the stages in order (single layers, added layers, covers, final).
//
// Invariants: base_ holds the abstraction prepared once (its layers replaced by each
// evaluation); set_ (the relation's D or w) and the fixed K are set by prepare and never change afterwards; every
// evaluated candidate appends exactly one row to result_.configurations; kept_ is the best
// full evaluation so far (ties keep the first). Internal to synth/search/.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/spec/relation.hpp"
#include "synth/dp/dp_checkpoint.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/search/candidates.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr::layer_search {

// A cover is kept when the objective drops by less than this (covers.cpp); the final does not
// give the cover back for a gain below it either (final_synthesis.cpp).
inline constexpr double cover_tolerance = 1e-4;

using Clock = std::chrono::steady_clock;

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

Outcome keep_outcome(const Synthesis& s, const Candidate& candidate, int configuration);
void restore_outcome(Synthesis& s, Outcome&& o);

// The search's objective (layers_auto.objective; the bound at synthesis.initial_state without
// it) of table t with `values` in place of t.value (same layout; early_stop.cpp: with the
// interval check's upper values, a certified upper bound of the objective).
double objective_with_values(const PolicyTable& t, const std::vector<double>& values, const Problem& problem);
// The mean of the table's initial lower bounds over the cell centres inside X (0 when none).
double mean_inside_bound(const PolicyTable& t);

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

  LayerSearchResult run();  // layer_search.cpp
  // The stages before any DP (prepare, sweep; run() starts with them unless done): the
  // variant search's screen reads the ε–δ curve and the output radii from here.
  void screen();
  // After screen(): the run's options and budget, its clock restarted (the outer search keeps
  // a screened search for its run: the abstraction is prepared once per variant).
  void restart(const LayerSearchOptions& options, double budget);
  const LayerSearchResult& partial() const { return result_; }
  // The grid layer's output radius per unit ε on each output axis (label_radius).
  Eigen::VectorXd output_radii() const;
  // The abstraction's method after prepare (never auto).
  AbstractionMethod method() const { return base_.choice.method; }

 private:
  const std::vector<EvaluatedConfiguration>& configurations() const { return result_.configurations; }
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

  // search_relation.cpp
  void prepare();
  void prepare_base(const Problem& sized);
  bool box_shape() const { return problem_.similarity_shape == RelationShape::box; }
  // The default relation (ellipsoid, u = û): pairs from the cache (pair). Otherwise (a box, or an
  // interface) every ε list is quantified by quantify_layers itself (layers_of).
  bool default_relation() const { return !box_shape() && problem_.interface.feedback == FeedbackMode::none; }
  void fix_relation(double& high);
  void fix_optimised_gain(double high);
  void adopt_fixed_gain(const LayerSimilarity& s, double at_epsilon);
  void fix_box();
  double label_radius(Eigen::Index axis) const;
  double reduction_radius(Eigen::Index axis) const;
  double composed_high(double high) const;
  double state_space_high() const;
  double excursion_high() const;

  // epsilon_curve.cpp
  void sweep();
  std::vector<double> label_breakpoints(double lo, double hi, int count);
  const PairSimilarity& pair(double from, double to);
  const LayerSimilarity& layers_of(const std::vector<double>& epsilon);
  PairSimilarity self_pair_of(double epsilon);

  // evaluation.cpp
  std::optional<double> evaluate(const Candidate& c, const std::string& stage, bool full = false);
  std::optional<double> evaluate_new(const Candidate& c, const std::string& stage, bool full);
  std::nullopt_t refuse(EvaluatedConfiguration& e, Clock::time_point start, std::string failure);
  double objective_of(const PolicyTable& t, double& at_x0, double& mean) const;
  double budget_left_for_one() const;
  std::int64_t problem_sweep_limit() const;
  std::int64_t affordable_sweeps(std::size_t layers, double seconds) const;
  std::int64_t candidate_cap(std::size_t layers) const;

  // early_stop.cpp
  double stop_threshold() const;
  bool stopped_by_probe(const Candidate& c, const LayerSimilarity& similarity, EvaluatedConfiguration& e,
                        SynthesisOptions so, const std::string& stage);
  std::optional<double> record_stopped(EvaluatedConfiguration& e, const Candidate& c, Clock::time_point start);

  // refinement.cpp
  bool try_refined_layer(Candidate& best, double& best_objective, size_t k, double epsilon);
  void refine(Candidate& best, double& best_objective);

  // covers.cpp
  std::optional<Box> payoff_cover(int k) const;
  void choose_covers(Candidate& best, double& best_objective);

  // final_synthesis.cpp
  Candidate take_kept();
  void finish(Candidate best);
  [[noreturn]] void no_feasible_configuration() const;

  const Problem& problem_;
  LayerSearchOptions options_;
  Clock::time_point start_;
  double budget_ = 0.0, stage_budget_ = 0.0;
  int max_layers_ = 2;
  Synthesis base_;
  SimilarityInput system_;
  ErrorSet set_;  // the unit error set every candidate uses (grid frame): the ellipsoid's D or a box's w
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
  std::optional<DpCheckpointState> probe_state_;  // the last probe's phase-1 state (early_stop.cpp), for its full DP
  std::int64_t last_full_sweeps_ = 0;  // phase-1 sweeps of the latest full evaluation (the probe's size)
  int dp_evaluations_ = 0;
  bool ranking_disabled_ = false;
  bool screened_ = false;
  std::map<std::string, std::optional<double>> seen_;
  std::vector<double> breakpoints_;  // all label breakpoints in the ε range, decreasing
  LayerSearchResult result_;
};

}  // namespace mlsr::layer_search
