// The layer search's evaluation of one candidate (its δ from the caches, its DP on the shared
// abstraction, its objective, its row in the report) and the sweep caps that keep every DP
// within the budget. See search_state.hpp.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "synth/search/candidates.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/search_text.hpp"

namespace mlsr::layer_search {
namespace {

// Problems whose full evaluations take longer than budget / this rank candidates with fewer DP sweeps.
constexpr double ranking_budget_fraction = 25.0;
// A ranking DP stops at this sup-norm change (every iterate is a valid lower bound, SPEC §6);
// on carpark2d_200 it takes 60 of the 108 sweeps and loses 0.004 of 0.554 at x0.
constexpr double ranking_tolerance = 1e-3;
// One candidate's DP may take at most this share of the budget (its sweeps are capped by it).
constexpr double candidate_budget_share = 0.2;
// A capped DP gets at least this many sweeps.
constexpr std::int64_t min_capped_sweeps = 10;

}  // namespace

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

// One real configuration: its δ from the pair cache, its DP on the shared
// abstraction. Returns the objective, or nothing when it was refused.
std::optional<double> Search::evaluate(const Candidate& c, const std::string& stage, bool full) {
  // A configuration already evaluated the same way is not run again.
  const std::string key = candidate_key(c, !full && ranking_iterations_ > 0);
  if (stage != "cover" && stage != "final") {
    if (auto it = seen_.find(key); it != seen_.end()) return it->second;
  }
  const auto o = evaluate_new(c, stage, full);
  seen_[key] = o;
  return o;
}

// A configuration refused before its DP ran: its row, with why and the time it took.
std::nullopt_t Search::refuse(EvaluatedConfiguration& e, Clock::time_point start, std::string failure) {
  e.failure = std::move(failure);
  e.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  result_.configurations.push_back(e);
  return std::nullopt;
}

std::optional<double> Search::evaluate_new(const Candidate& c, const std::string& stage, bool full) {
  const auto t = Clock::now();
  EvaluatedConfiguration e;
  e.index = static_cast<int>(configurations().size());
  e.stage = stage;
  e.epsilon = c.epsilon;
  e.cover = c.cover;
  e.bound_at_initial_state = e.upper_objective = std::numeric_limits<double>::quiet_NaN();
  LayerSimilarity similarity;
  if (default_relation()) {
    SimilarityInput in = system_;
    in.epsilon = c.epsilon;
    similarity = assemble_layers(in, set_, [&](double a, double b) { return pair(a, b); });
  } else {
    try {
      similarity = layers_of(c.epsilon);
    } catch (const Error& error) {
      if (error.kind() != ErrorKind::bad_input) throw;
      e.delta = Eigen::MatrixXd::Ones(static_cast<Eigen::Index>(c.epsilon.size()), static_cast<Eigen::Index>(c.epsilon.size()));
      return refuse(e, t, error.what());
    }
  }
  e.delta = similarity.delta;
  for (Eigen::Index i = 0; i < e.delta.rows(); ++i)
    if (!(e.delta(i, i) < 1.0))
      return refuse(e, t, "LMI infeasible for pair (" + std::to_string(i + 1) + ", " + std::to_string(i + 1) + ")");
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
  std::int64_t resumed = 0;  // the sweeps the full DP did not repeat (the probe's, resumed from)
  try {
    if (stopped_by_probe(c, similarity, e, so, stage)) return record_stopped(e, c, t);
    // A probe that did not stop the candidate lends its phase-1 state: the DP resumes there.
    DpCheckpoint resume;
    if (probe_state_) {
      resumed = probe_state_->iterations;
      resume.resume = &*probe_state_;
      so.dp_hooks = &resume;
    }
    synthesize_layers(base_, specs(c), so, &similarity);
    probe_state_.reset();
  } catch (const Error& error) {
    if (error.kind() != ErrorKind::bad_input) throw;
    return refuse(e, t, error.what());
  }
  const PolicyTable table = make_policy_table(base_);
  e.evaluated = true;
  e.iterations = base_.dp.iterations;
  e.converged = base_.dp.converged;
  e.sweeps += base_.dp.sweeps() - resumed;
  result_.total_sweeps += base_.dp.sweeps() - resumed;
  e.resumed_sweeps = resumed;
  if (!e.ranking) last_full_sweeps_ = e.iterations;
  if (e.capped && !e.converged && e.failure.empty())
    e.failure = "DP capped at " + std::to_string(e.max_iterations) + " sweeps by the budget (a valid, lower bound)";
  dp_seconds_ += base_.seconds.dp;
  dp_sweep_layers_ += static_cast<double>(std::max<std::int64_t>(1, base_.dp.sweeps() - resumed)) * static_cast<double>(c.epsilon.size());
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
  const bool first_evaluation = dp_evaluations_++ == 0;
  if (first_evaluation && options_.refuse_small_budget && elapsed() > budget_)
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

// A candidate dropped by its probe (early_stop.cpp): its row, with the probe's cost.
std::optional<double> Search::record_stopped(EvaluatedConfiguration& e, const Candidate& c, Clock::time_point start) {
  e.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (options_.synthesis.progress)
    std::fprintf(stderr, "mlsr tune: [%d] %s ε = %s: %s (%.2f s)\n", e.index, e.stage.c_str(),
                 epsilon_list(c.epsilon).c_str(), e.failure.c_str(), e.seconds);
  ++dp_evaluations_;
  result_.configurations.push_back(e);
  return e.objective;
}

double mean_inside_bound(const PolicyTable& t) {
  double sum = 0.0;
  std::int64_t count = 0;
  for (size_t c = 0; c < t.initial_lower_bound.size(); ++c)
    if (t.inside[c]) {
      sum += t.initial_lower_bound[c];
      ++count;
    }
  return count ? sum / static_cast<double>(count) : 0.0;
}

double Search::objective_of(const PolicyTable& t, double& at_x0, double& mean) const {
  at_x0 = std::numeric_limits<double>::quiet_NaN();
  if (problem_.initial_state) at_x0 = initial_decision(t, *problem_.initial_state).lower_bound;
  mean = mean_inside_bound(t);
  return problem_.layers_auto->objective == LayerObjective::mean ? mean : at_x0;
}

// Seconds left after one more evaluation and the final re-synthesis.
double Search::budget_left_for_one() const {
  return std::min(budget_, stage_budget_) - elapsed() - typical_evaluation_ - std::max(typical_evaluation_, full_evaluation_);
}

std::int64_t Search::problem_sweep_limit() const {
  return options_.synthesis.max_iterations > 0 ? options_.synthesis.max_iterations : base_.problem.max_iterations;
}

// The sweeps of a DP with `layers` layers that fit in `seconds`, at the seconds per sweep and
// layer measured on the DPs so far (at least min_capped_sweeps; 0: nothing measured yet, no cap).
std::int64_t Search::affordable_sweeps(std::size_t layers, double seconds) const {
  if (!(dp_sweep_layers_ > 0.0) || !(dp_seconds_ > 0.0)) return 0;
  const double seconds_per_sweep = dp_seconds_ / dp_sweep_layers_ * static_cast<double>(layers);
  return std::max(min_capped_sweeps, static_cast<std::int64_t>(std::floor(seconds / seconds_per_sweep)));
}

// The sweeps a candidate may run: its share of the time left after the final's reserve.
std::int64_t Search::candidate_cap(std::size_t layers) const {
  if (options_.candidate_sweep_cap > 0) return options_.candidate_sweep_cap;
  const double left = std::min(budget_, stage_budget_) - elapsed() - std::max(typical_evaluation_, full_evaluation_);
  return affordable_sweeps(layers, std::min(candidate_budget_share * budget_, left));
}

}  // namespace mlsr::layer_search
