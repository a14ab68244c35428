// The layer search's early stop (layer_search.hpp, LayerSearchOptions::early_stop): a candidate
// that cannot win is dropped after a short probe DP instead of its full DP.
//
// The probe runs phase 1 for a few sweeps, then the interval check (synth/dp/interval_check.cpp,
// docs/solver.md). When the check passes it yields U′ with T̂U′ ≤ U′, T̂ the upper operator
// (every expectation rounded up), hence T_δU′ ≤ U′ for the candidate's own robust operator
// T_δ; T_δ is monotone, so by Knaster–Tarski U′ ≥ the least fixed point V* of T_δ on this
// abstraction, slot by slot. Every value the candidate's full DP could report — any certified
// iterate, converged or capped, with extrapolation or policy steps — is ≤ V* (SPEC §6,
// docs/solver.md). The objective (the bound at x0: the largest value over the layers whose
// relation contains x0, or the mean of those per cell) is monotone in the values, so the
// objective computed from U′ is ≥ the objective of the candidate's full DP: a certified upper
// bound. When it is below the best full objective found so far, the full DP could only lose
// to that candidate; the search compares objectives only by "better than the best so far", so
// dropping the candidate (with its probe's valid, lower objective, below that best too)
// leaves every decision, and the winner, as an exhaustive evaluation would have them.
// Before any full evaluation, the threshold is options.stop_below: the best bound of an
// earlier variant of the outer search (variant_search.hpp).
// A probe that is not stopped is not wasted: its candidate's full DP resumes from the probe's
// phase-1 state (ProbeCapture below), with the same bits as a DP from V ≡ 0.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "common/files/policy_table.hpp"
#include "synth/dp/dp_checkpoint.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/search_text.hpp"

namespace mlsr::layer_search {
namespace {

// A probe is stopped only below the best by more than this (the search's tie tolerances are 1e-12).
constexpr double stop_margin = 1e-9;
// The probe's sweeps: an eighth of the last full evaluation's, at least this; its interval
// check at most probe_upper_rounds sweeps (a probe that is not stopped is wasted work).
constexpr std::int64_t min_probe_sweeps = 8;
constexpr std::int64_t probe_share = 8;
constexpr int probe_upper_rounds = 8;

// The probe's hooks: they keep the phase-1 state at a sweep boundary j ≤ probe − resume_slack
// taken before any policy step. Every decision of phase 1 up to j is the same whatever
// max_iterations ≥ j + resume_slack (an extrapolation needs a sweep left, a policy step two and
// its GMRES budget depends on the sweeps left: none was taken), so the state is bitwise the one
// the candidate's full DP reaches at j, and the full DP resumed from it (dp_checkpoint.hpp)
// ends with the same bits as one from V ≡ 0, without repeating the probe's j sweeps.
constexpr std::int64_t resume_slack = 3;
// Boundaries (at most this many before probe − resume_slack) where a state is copied.
constexpr std::int64_t resume_window = 4;

struct ProbeCapture {
  explicit ProbeCapture(std::int64_t probe_sweeps) : probe(probe_sweeps) {
    hooks.at_sweep = [this](DpSweepPhase phase, std::int64_t count) {
      if (phase == DpSweepPhase::policy_step) policy_seen = true;
      if (phase == DpSweepPhase::value_iteration) sweeps = count;
    };
    hooks.due = [this] {
      return !policy_seen && sweeps + resume_slack <= this->probe && sweeps + resume_slack + resume_window >= this->probe;
    };
    hooks.write = [this](const DpCheckpointState& c) {
      if (c.phase != DpCheckpointPhase::value_iteration || c.iterations + resume_slack > this->probe) return;
      state = c;
      kept = true;
    };
  }
  std::int64_t probe = 0, sweeps = 0;
  bool policy_seen = false, kept = false;
  DpCheckpointState state;
  DpCheckpoint hooks;
};

}  // namespace

double Search::stop_threshold() const {
  if (kept_) return configurations()[static_cast<size_t>(kept_->configuration)].objective;
  return options_.stop_below;
}

// The objective of the table with `values` (the interval check's upper values) in place of its own.
double objective_with_values(const PolicyTable& t, const std::vector<double>& values, const Problem& problem) {
  PolicyTable u = t;
  u.value = values;
  if (problem.layers_auto && problem.layers_auto->objective == LayerObjective::mean) {
    double sum = 0.0;
    std::int64_t count = 0;
    for (size_t c = 0; c < u.inside.size(); ++c)
      if (u.inside[c]) {
        sum += initial_decision(u, u.cell_point(static_cast<std::int64_t>(c))).lower_bound;
        ++count;
      }
    return count ? sum / static_cast<double>(count) : 0.0;
  }
  if (!problem.initial_state) return std::numeric_limits<double>::quiet_NaN();
  return initial_decision(u, *problem.initial_state).lower_bound;
}

// Runs the probe for a full (not ranking) candidate; true when it is dropped (e then holds the
// probe's lower objective, its upper bound and why). False: the full DP is to run.
bool Search::stopped_by_probe(const Candidate& c, const LayerSimilarity& similarity, EvaluatedConfiguration& e,
                              SynthesisOptions so, const std::string& stage) {
  e.upper_objective = std::numeric_limits<double>::quiet_NaN();
  probe_state_.reset();
  // Refinements move one ε of the best a little: their bounds are close to the best's and a
  // probe would rarely stop them; single layers and added layers are probed.
  if (!options_.early_stop || e.ranking || (stage != "single" && stage != "add")) return false;
  const double threshold = stop_threshold();
  if (!(threshold > stop_margin)) return false;
  const std::int64_t probe =
      options_.probe_sweeps > 0 ? options_.probe_sweeps : std::max(min_probe_sweeps, last_full_sweeps_ / probe_share);
  if (probe >= e.max_iterations) return false;
  so.max_iterations = probe;
  so.interval_check = true;
  so.interval_check_rounds = probe_upper_rounds;
  ProbeCapture capture(probe);
  so.dp_hooks = &capture.hooks;
  synthesize_layers(base_, specs(c), so, &similarity);
  // The full DP resumes from the kept state unless the probe's policy steps were off for memory
  // (the full DP would then take decisions the probe did not).
  const bool steps_off = std::any_of(base_.warnings.begin(), base_.warnings.end(),
                                     [](const std::string& w) { return w.rfind("policy steps are off", 0) == 0; });
  if (capture.kept && !steps_off) probe_state_ = std::move(capture.state);
  e.sweeps += base_.dp.sweeps();
  result_.total_sweeps += base_.dp.sweeps();
  dp_seconds_ += base_.seconds.dp;
  dp_sweep_layers_ += static_cast<double>(std::max<std::int64_t>(1, base_.dp.sweeps())) * static_cast<double>(c.epsilon.size());
  if (!base_.dp.upper_certified) return false;
  const PolicyTable table = make_policy_table(base_);
  e.upper_objective = objective_with_values(table, base_.dp.upper_value, problem_);
  if (!(e.upper_objective < threshold - stop_margin)) return false;
  e.evaluated = true;
  e.stopped_early = true;
  e.iterations = base_.dp.iterations;
  e.converged = base_.dp.converged;
  e.objective = objective_of(table, e.bound_at_initial_state, e.mean_bound);
  std::ostringstream m;
  m << "stopped early after " << base_.dp.iterations << " sweeps (+" << base_.dp.upper_iterations
    << " of the interval check): certified upper bound " << format(e.upper_objective) << " < best lower bound "
    << format(threshold);
  e.failure = m.str();
  return true;
}

}  // namespace mlsr::layer_search
