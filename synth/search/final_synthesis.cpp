// The layer search's result: the winner's synthesis at the problem's full settings (re-run, or
// a kept full evaluation taken as it is), the written problem, and the error when nothing is
// feasible. See search_state.hpp.
#include <cstdio>
#include <sstream>

#include "common/core/error.hpp"
#include "synth/search/candidates.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/search_text.hpp"
#include "synth/search/tuned_problem.hpp"

namespace mlsr::layer_search {
namespace {

// The final is re-run (for the interval check's gap) only when the time left covers this
// multiple of the winner's own evaluation; else that evaluation's DP is taken as it is.
constexpr double final_rerun_margin = 1.2;

}  // namespace

// The kept full evaluation becomes the final as it is: its DP goes back into base_, and a
// `final` row that points to it (`reused`) is added. Returns its candidate.
Candidate Search::take_kept() {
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
void Search::finish(Candidate best) {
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
    // best bound it has: that evaluation, taken as it is (its DP is kept), like the reuse above —
    // only when it gains more than the cover tolerance: an evaluation is not a final (no interval
    // check, no progress optimisation, no bound within the horizon), and the cover stage already
    // traded that much objective for a smaller DP (carpark1d_auto: 5e-9 above the covered final).
    if (kept_ && !kept_is_best &&
        configurations()[static_cast<size_t>(kept_->configuration)].objective > *final_objective + cover_tolerance) {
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

[[noreturn]] void Search::no_feasible_configuration() const {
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

}  // namespace mlsr::layer_search
