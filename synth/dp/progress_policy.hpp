// The progress optimisation after the bound (issue #28; docs/solver.md, "Steps to acceptance").
//
// Input: a converged bound (RobustDpResult of robust_dynamic_program: certified values V and
// the policy μ0) on one of the four abstraction modes (exact, separable, snapped, block), and a
// slack η > 0.
//
// 1. Restriction: at each slot s = (x̂, q, i) the actions a = (û, j) whose Bellman value at V,
//    Q(s, a) = clip01(Σ P(x̂'|x̂,û) · min_{q' ∈ Q⁺_εj} v_V(x̂', q', j) − δ_ij), is ≥ V(s) − η.
//    μ0(s) is among them (V ≤ T^μ0 V, the DP's certificate).
// 2. Steps: on the restricted product, the stochastic shortest path of the expected number of
//    steps until the run is decided, worst case over the ε-successors:
//      S(s) = min_{a allowed} 1 + Σ_x̂' P(x̂'|x̂,û) · max_{q' ∈ Q⁺(q, x̂')} h_S(x̂', q', j),
//    Q⁺ the successors of settings.step_labels (the synthesis: the cell centres' own labels, the
//    nominal run) or, without them, the worst case Q⁺_εj,
//    h_S = 0 at accepting q' and at sinks, outside X, with an empty Q⁺ or no layer (the run is
//    decided: accepted or failed; dropped mass also ends the run), else S(x̂', q', k*) with k*
//    the layer the controller takes there (the best k ≤ j by V, ties → lowest k). Value
//    iteration from S ≡ 0 (monotone from below: S_k = the least expected min(T, k)); slots whose
//    S still grows after the budget (no proper allowed policy: an improper loop, within the
//    budget's resolution) get S = +inf and keep μ0. Elsewhere the argmin is taken (μ0 on ties).
// 3. optimise_progress also re-evaluates the new policy's robust value with the DP's own operator
//    (evaluate_robust_policy) from the start V − 2η·S (clipped at 0), which is below T^μ of itself
//    where the steps have settled (docs/solver.md) — a start only: the solver checks it, lowers
//    it where needed, and certifies its result by its own monotone sweeps. That value is the bound.
//
// Expectations come from the same abstraction objects as the DP (exact rows, separable or block
// contractions, snapped convolution), over the DP's slots (synth/dp/slot_layout.hpp), with its
// switching range (switch_targets) and its layer tie-break (BestLayer); the steps are estimates
// (no guarantee rests on them), the values of step 3 are the guarantee. One process only.
// OpenMP over cells; the result does not depend on the thread count.
#pragma once

#include <cstdint>
#include <vector>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/robust_dp.hpp"

namespace mlsr {

struct ProgressSettings {
  double slack = 1e-6;                  // η
  std::int64_t max_sweeps = 1000;       // the steps' value iteration (each sweep reads the abstraction once)
  double tolerance = 1e-5;              // stop when no slot's S changes by more than this × max(1, S)
  double cap = 1e7;                     // S at or above this is +inf (undecided)
  // The DFA successors the steps follow: nullptr — the worst case over Q⁺_εj (max over q');
  // else these (per cell and state, e.g. the labels of the cell centres, ε = 0: the nominal run).
  const EpsilonSuccessors* step_labels = nullptr;
  int threads = 0;  // the most OpenMP threads (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp)
};

struct ProgressChoice {
  // Result layout L × Q × cells (RobustDpResult::index). expected_steps: S of the stored policy
  // (+inf: undecided, μ0 kept), 0 at accepting q and where no layer exists.
  std::vector<std::int32_t> input, next_layer;
  std::vector<double> expected_steps;
  std::vector<double> last_iterate;  // the steps' last iterate S_k (finite also where undecided), same layout
  std::int64_t sweeps = 0;        // expectation sweeps: 1 (restriction) + the steps' iteration
  bool converged = false;         // every finite S changed by less than the tolerance in the last sweep
  std::int64_t changed_slots = 0, undecided_slots = 0, allowed_actions = 0;
};

ProgressChoice progress_policy(const Abstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings);
ProgressChoice progress_policy(const SeparableAbstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings);
ProgressChoice progress_policy(const SnappedAbstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings);
ProgressChoice progress_policy(const BlockAbstraction& abstraction, const Dfa& dfa,
                               const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                               const LayerStructure& layers, const std::vector<std::uint8_t>& inside,
                               const RobustDpResult& bound, const ProgressSettings& settings);

// The start of the re-evaluation: max(0, V − 2η·S) at active slots (S the steps' last iterate),
// V elsewhere; evaluate_robust_policy lowers it where it is not below T^μ of itself.
std::vector<double> progress_evaluation_start(const RobustDpResult& bound, const ProgressChoice& choice, double slack);

// What the optimisation did, for the policy file and the reports.
struct ProgressSummary {
  bool applied = false;
  double slack = 0.0;
  std::vector<double> expected_steps;  // ProgressChoice::expected_steps
  std::int64_t sweeps = 0, evaluation_sweeps = 0;
  bool evaluation_certified = false, evaluation_converged = false;
  // max over active slots of (the bound's value − the re-evaluated value), ≥ 0 when the
  // restricted policy is worse somewhere; and the same over the cell centres' initial bounds.
  double drop = 0.0, initial_drop = 0.0;
  std::int64_t changed_slots = 0, undecided_slots = 0;
  std::vector<double> bound_value;  // the unrestricted bound's values (RobustDpResult::value before)
  double seconds = 0.0;
};

}  // namespace mlsr
