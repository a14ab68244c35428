// Multi-layered robust dynamic programming (SPEC §6, paper §IV).
//
// For active DFA states q and layers i existing at (x̂, q):
//   T(V)(x̂,q,i) = max_(û,j) clip01( Σ_x̂' P(x̂'|x̂,û) · min_{q'∈Q⁺_εj(q, C x̂')} v(x̂',q',j) − c_ij )
//   v(x̂',q',j) = 1 if q' accepting, 0 if q' is a sink, else V(x̂',q',≤j),
//   V(x̂',q',≤j) = max over layers k ≤ j existing at (x̂',q') of V(x̂',q',k) (0 if none),
// with c_ij = δ_ij + s + cost_floor, s the rounding slack of the row's expectation
// (common/core/rounding_slack.hpp), so that the computed operator T̃ lies below the
// exact operator with cost δ_ij + cost_floor > 0; V = 0 wherever a layer does not
// exist. j ranges over all layers (optimised switching) or is fixed per (i, x̂) by
// the LayerStructure.
//
// Solver (docs/solver.md): value iteration from V ≡ 0, Jacobi (every mode) or
// Gauss–Seidel (exact mode, serial), with optional extrapolation steps. The policy
// is the maximiser of the last sweep (candidate_wins: the previous choice is kept
// unless a candidate is strictly better; among new candidates the lowest input
// index, then the lowest layer). Certificate: when the last sweep was monotone (no
// value decreased, checked slot by slot), its values V and policy μ satisfy
// V ≤ T^μ(V) for the exact operator with cost δ + cost_floor, whose fixed point is
// unique (c_min > 0), so V ≤ that fixed point ≤ the robust value of the stored
// policy μ — whatever the stopping point. An extrapolated point is kept only if
// the sweep after it is monotone (else the last certified values are restored).
// Policy steps (docs/solver.md): at a certified point the current policy's linear
// evaluation (choices, min/max selectors and clamped slots fixed, cost raised by κ) is
// solved by restarted GMRES (synth/dp/gmres.hpp), each product a counted policy-only sweep;
// the solution clipped to [0, 1] is a candidate like an extrapolated point: kept only if
// the next full sweep is monotone, else the saved certified state is restored.
// If the last sweep was not monotone (not expected: T̃ is monotone), the old second
// phase runs: evaluation of the stored policy alone from V ≡ 0.
// Interval check (upper_bound): from a start above V, sweeps of the upper operator T̂
// (expectations rounded up by their slack, cost δ − slack − floor) until one does
// not increase any slot; its output U′ then satisfies T_δU′ ≤ U′ and is ≥ the optimal
// robust value on the abstraction (Knaster–Tarski; docs/solver.md). It reports U′ and the
// gap max(U′ − V); the values and the policy are those of phase 1.
// The expectations Σ_x̂' P(x̂'|x̂,û)·(…) come from one of the four abstraction modes: the exact
// sparse rows, the separable or block contractions or the snapped convolution
// (common/abstraction/*_abstraction.hpp); all four give the same choices and ties for the same
// kernel. OpenMP over cells; results do not depend on the thread count.
// The solver's parts, one algorithm a file: synth/dp/dp_run.hpp (the stages of one run) and
// the files it names.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "synth/dp/dp_checkpoint.hpp"
#include "synth/dp/layer_structure.hpp"

namespace mlsr {

// The communication of a distributed DP (synth/pipeline/distributed_dp.hpp, docs/distributed.md);
// none (nullptr) for one process. Every global decision of the solver (stopping, the
// monotone check, extrapolation) is taken from numbers reduced through these calls, so
// that every rank sees the same numbers as the single-process run. Jacobi sweeps only.
struct DpCommunication {
  std::int64_t read_cells = 0;  // rows of the W array the kernel reads (its halo included)
  // Fills read (read_cells × K) from this rank's W (its cells × K) and the other ranks'.
  std::function<void(const double* local, int K, double* read)> exchange;
  // In place, element by element, the maximum over all ranks (flags as 0/1: max is "or").
  std::function<void(double* values, int count)> max;
  // Reproducible sums: `partials` holds this rank's partial sums, k per axis-0 row of its
  // slab (rows × k, rows ascending); `out` (k) receives, on every rank, the sum over all the
  // grid's rows in ascending row order (the same additions as one process would do).
  std::function<void(const double* partials, std::int64_t rows, int k, double* out)> sum_rows;
};

struct RobustDpSettings {
  double tolerance = 1e-6;
  std::int64_t max_iterations = 10000;
  bool progress = false;  // report on stderr when a phase runs longer than ~2 s
  // Below this many cells a sweep is cheaper than waking the thread team.
  std::int64_t min_parallel_cells = 512;
  bool gauss_seidel = false;  // exact mode only (ignored by the fast modes)
  // Extrapolation steps (each checked by the next sweep, kept only if that sweep is monotone).
  bool extrapolate = true;
  double extrapolation_damping = 0.9;       // θ: the largest step (halved after a rejected step, doubled after a kept one)
  double extrapolation_ratio_spread = 0.005;  // a step needs |ρ_k − ρ_{k−1}| ≤ this · (1 − ρ_k)
  // The interval check after phase 1 (docs/solver.md): an upper bound of the optimal robust
  // value by the upper operator (expectations rounded up), in at most `upper_rounds` sweeps.
  bool upper_bound = true;
  int upper_rounds = 32;
  // The most OpenMP threads (≤ 0: omp_get_max_threads() of the caller), passed to every
  // parallel region (common/core/thread_count.hpp); the DP never sets OpenMP's count.
  int threads = 0;
  // Choose 1 or `threads` per sweep by measured sweep times (results do not depend on it).
  bool adaptive_threads = true;
  // Policy steps (docs/solver.md): at a certified point, the linear evaluation of the current
  // policy (its choices and min/max selectors fixed, cost raised by a margin κ) is solved by
  // restarted GMRES, each product one policy-only sweep; the solution, clipped to [0, 1], is
  // kept only if the next (full) sweep is monotone, like an extrapolation step.
  bool policy_steps = true;
  double policy_start = 0.03;             // the first step once a certified sweep changed less than this
  double policy_margin = 0.0;             // κ; 0: tolerance/1000, and no steps below tolerance 1e-9 (tests: < 0 forces refusals)
  std::int64_t policy_min_remaining = 200;  // ... and value iteration would need more sweeps than this
  double policy_forcing = 1e-4;           // a step's margin: max(κ, this × the last sweep's change)
  int policy_restart = 20;                // GMRES vectors per cycle (memory: restart + 2 value arrays)
  std::int64_t policy_max_sweeps = 400;   // products per step
  // Cells per axis-0 row of the grid: the unit of the reproducible sums (DpCommunication::sum_rows);
  // 0: all cells are one row (a single process only; a distributed run then takes no policy steps).
  std::int64_t row_cells = 0;
  // Run the policy evaluation (phase 2) even when phase 1 ends certified (tests).
  bool force_policy_evaluation = false;
  // The worst-case probability that a run of the fixed policy (FixedPolicy with its start, 1 at
  // every slot, and controller_values) is still undecided after k steps: sweeps of
  // u ← Σ P·max_{q' ∈ Q⁺} u(x̂', q', κ) with 0 at accepting and sink states, no cost, each
  // expectation rounded up by its slack (an upper bound; synth/dp/horizon_bound.hpp). The sweeps
  // decrease, so no phase 2; result.largest_value is max u and result.tail_factor a factor f with
  // u_H ≤ f · u (H = tail_horizon; synth/dp/undecided_tail.cpp). tail_margin > 0: stop once
  // f · max u ≤ tail_margin, or once that bound has stalled (< 1 % gained in 32 sweeps).
  bool undecided = false;
  double tail_margin = 0.0;
  // Phase 1 also stops (as converged) after a monotone sweep that leaves no present slot more
  // than stop_margin below these values (result layout L × Q × cells; not owned; nullptr: off).
  const std::vector<double>* stop_values = nullptr;
  double stop_margin = 0.0;
  std::int64_t tail_horizon = 0;  // H of the tail rule (≥ max_iterations)
  const DpCommunication* communication = nullptr;  // distributed run (not owned)
  // Checkpoints of an optimising run (synth/dp/dp_checkpoint.hpp; not owned): the state at
  // phase 1's sweep boundaries when due and at its end, a resume from one (distributed: each
  // rank's slab, decided together). While it writes, a stop (check_interruption) is taken at
  // the next boundary, after a checkpoint.
  const DpCheckpoint* checkpoint = nullptr;
};

// What one phase of the DP cost: its sweeps, seconds and, where the kernel counts them (the
// block mode, common/abstraction/block_stage.hpp: zeros skipped), its multiply-adds (−1: not counted).
struct DpPhaseCost {
  std::int64_t sweeps = 0;
  double seconds = 0.0;
  double multiply_adds = -1.0;
};

struct RobustDpResult {
  int num_layers = 0, num_states = 0;
  std::int64_t num_cells = 0;
  // Each L × Q × cells in C order: index (i·Q + q)·cells + x̂. value is 1 at
  // accepting q and 0 where the layer does not exist; input and next_layer are
  // -1 there.
  std::vector<double> value;
  std::vector<std::int32_t> input;
  std::vector<std::int32_t> next_layer;
  std::int64_t iterations = 0;             // phase 1 sweeps (extrapolation and policy-step checks, policy sweeps)
  bool converged = false;                  // phase 1 reached the tolerance
  double residual = 0.0;                   // last phase-1 sup-norm change
  bool certified = false;                  // the last phase-1 sweep was monotone (no phase 2 needed)
  std::int64_t extrapolations_accepted = 0, extrapolations_rejected = 0;
  // Policy steps: kept / refused by their check sweep; policy_sweeps counts their GMRES
  // products (policy-only sweeps, part of iterations).
  std::int64_t policy_steps_accepted = 0, policy_steps_rejected = 0, policy_sweeps = 0;
  // The interval check (docs/solver.md): when upper_certified, upper_value ≥ the least fixed
  // point of the paper's operator T_δ on this abstraction (the optimal robust value; same
  // layout as value, empty otherwise) and gap = max over active slots of upper_value − value.
  // upper_iterations counts its sweeps (in sweeps()), passed or not.
  std::int64_t upper_iterations = 0;
  bool upper_certified = false;
  double gap = -1.0;                       // −1: not computed
  std::vector<double> upper_value;
  std::int64_t evaluation_iterations = 0;  // phase 2 (0 when certified)
  bool evaluation_converged = false;
  double evaluation_residual = 0.0;
  double seconds = 0.0;
  double largest_value = 0.0;  // RobustDpSettings::undecided: max over present slots of the values
  double tail_factor = 1.0;    // RobustDpSettings::undecided: u_H ≤ tail_factor · value
  // Phase 1 (its policy steps' sweeps included), the interval check, phase 2.
  DpPhaseCost value_iteration_cost, upper_check_cost, policy_evaluation_cost;

  std::int64_t sweeps() const { return iterations + evaluation_iterations + upper_iterations; }

  std::int64_t index(int layer, int q, std::int64_t cell) const {
    return (static_cast<std::int64_t>(layer) * num_states + q) * num_cells + cell;
  }
};

// A fixed stationary policy for evaluate_robust_policy, in the result layout L × Q × cells
// (RobustDpResult::index): at every slot where the layer exists (and q is active) an input
// index in [0, M) and a next layer in [0, L) allowed by the layer structure (fixed switching:
// its rule's layer). start: the values to start from (clipped to [0, 1]); nullptr: V ≡ 0.
// controller_values: the values the controller picks its layer after a step by (the best k ≤ j
// present, ties → lowest k, common/files/best_layer.hpp; the stored policy's values), so that
// the evaluation is that of the refined controller itself; nullptr: the best layer by the
// iterate (the DP's operator).
struct FixedPolicy {
  const std::vector<std::int32_t>* input = nullptr;
  const std::vector<std::int32_t>* next_layer = nullptr;
  const std::vector<double>* start = nullptr;
  const std::vector<double>* controller_values = nullptr;
};

// Whether a DP with these settings can take policy steps at all: they are on, some active
// DFA state lies on a cycle of active states (else the values are exact after a chain's
// length of sweeps), and the tolerance leaves room for the margin κ (≥ 1e-9, or a κ given).
// The memory check counts the GMRES basis only then (synth/pipeline/dp_memory.hpp).
bool policy_steps_can_run(const Dfa& dfa, const RobustDpSettings& settings);

// successors[j] = Q⁺_εj for layer j; delta is L × L (row = from-layer).
RobustDpResult robust_dynamic_program(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);
RobustDpResult robust_dynamic_program(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);
RobustDpResult robust_dynamic_program(const BlockAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);
RobustDpResult robust_dynamic_program(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);

// The robust value of a fixed policy (the progress optimisation's re-evaluation, docs/solver.md):
// the same solver as robust_dynamic_program with the maximum over (û, j) replaced by the policy's
// own choice — T̃^μ instead of T̃ — from `start`: value iteration with its extrapolation and
// policy steps, each kept only when the next sweep is monotone. The returned values are
// certified exactly as the DP's (a monotone last sweep: V ≤ T̃^μ V, so V ≤ the robust value of
// μ, whatever the start); if the last sweep was not monotone (a start above T̃^μ of itself),
// μ is evaluated from V ≡ 0 (phase 2), sound as every iterate from 0 is. No interval check
// (settings.upper_bound is ignored); distributed like the DP (settings.communication). iterations counts the sweeps from the
// start, evaluation_iterations those from 0.
RobustDpResult evaluate_robust_policy(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy);
RobustDpResult evaluate_robust_policy(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy);
RobustDpResult evaluate_robust_policy(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy);
RobustDpResult evaluate_robust_policy(const BlockAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                      const LayerStructure& layers, const RobustDpSettings& settings,
                                      const FixedPolicy& policy);

}  // namespace mlsr
