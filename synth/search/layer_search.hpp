// The automatic choice of layers (SPEC §13, docs/tuning.md): for a problem with
// [layers_auto], the ε of each layer and each layer's cover.
//
// Input: a problem with layers_auto (count 1–4 or auto, objective, budget).
// Output: every evaluated configuration (ε, covers, δ table, bound, time,
// why it failed) and the winner, re-synthesised at full resolution (its
// Synthesis is the one `mlsr synth` on the written problem reproduces;
// layer_search_result.hpp, tuned_problem.hpp).
//
// Guarantee: every number the search reports as a bound is the bound of a real
// configuration: its δ come from quantify_pair (the same as quantify_layers)
// and its values from the robust DP on the problem's own abstraction. A
// configuration ranked with fewer DP sweeps, or whose DP was capped by the
// remaining budget, reports the (valid, lower) bound of that truncated DP and
// says so. The winner's synthesis is that of the problem's full settings (plus
// the cap, written into the problem when the cap was reached): re-run, or,
// when the budget is spent and the winner was evaluated exactly so, that
// evaluation's own DP (then without the interval check's gap).
//
// The relation is fixed once for the whole search and written into the result, so the
// written problem needs no search to reproduce the bound: D (the problem's, or computed from
// one layer-1 self-pair, SPEC §5); a box relation (SPEC §15) its w (written when computed);
// feedback "optimised" with the ellipsoid its K and D (D = ρ*² X⁻¹, tight at the invariant
// ellipsoid's output radius ρ*), written as "given". With a box or an interface each
// candidate's layers are quantified by quantify_layers itself (box pairs, a gain K_ij per pair
// for feedback "optimised", the closed loop for "given"), the quantifier the synthesis of the
// written problem uses. With a [reduction] (SPEC §12, docs/reduction.md) R_r is quantified
// once, for grid layers up to reduction.cover_epsilon (the problem's, or ε_high; written into
// the result), with the D every candidate then uses (for the optimised ellipsoid: its K and D
// fixed on the reduced grid first); ε_high is lowered so that the composed output set
// (ε_r + ε_i) fits in a region.
#pragma once

#include <cstdint>

#include "common/spec/problem.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/search/layer_search_result.hpp"
#include "synth/search/tuned_problem.hpp"  // what callers write the result with

namespace mlsr {

struct LayerSearchOptions {
  SynthesisOptions synthesis;  // memory limit; progress also reports each evaluation
  int sweep_points = 10;       // ε–δ curve points on [ε_low, ε_high]
  // > 0: every candidate's DP stops after this many sweeps (0: the cap comes from the
  // budget); the final then runs with at least the winner's own sweeps. For tests and
  // reproducible searches.
  std::int64_t candidate_sweep_cap = 0;
  // true: a winner evaluated with the final's settings is taken as it is even with budget
  // left (no re-run, no gap). false: only when the budget is spent.
  bool always_reuse_final = false;
  // > 0: the final re-synthesis stops after this many sweeps (tests: a truncated final, which
  // must not make the search return less than a full evaluation it already has).
  std::int64_t final_sweep_cap = 0;
  // Early stop (early_stop.cpp): a full candidate evaluation first runs a probe DP of
  // probe_sweeps sweeps (0: an eighth of the last full evaluation's, at least 8) with the
  // interval check; when its certified upper bound of the objective is below the best full
  // objective so far (before any: below stop_below, the best bound of an earlier outer search
  // variant), the candidate is dropped with that upper bound, without its full DP.
  bool early_stop = true;
  std::int64_t probe_sweeps = 0;
  double stop_below = 0.0;
  // > 0: when the best single layer (a full DP, not a ranking one) is below this — the best
  // single layer of an earlier outer search variant —, the search is abandoned after its single
  // layers (a heuristic of the outer search: a variant whose single layers lose to another's
  // rarely wins with more layers; it costs no soundness, only maybe a better variant).
  double abandon_below_single = 0.0;
  // false: a first evaluation that ends past the budget is kept (the search then stops there and
  // returns it) instead of refusing the budget; the outer search's variants, whose shares are
  // parts of one budget (on bas4d a 24 s share ended a 40 s DP of 0.675 at x0 that way).
  bool refuse_small_budget = true;
};

// Throws Error (bad_input) when the problem has no layers_auto, when the
// budget cannot cover preparing and evaluating one configuration (naming
// layers_auto.budget_seconds and the time measured), and when no
// configuration is feasible (naming the ε range and each failure).
LayerSearchResult search_layers(const Problem& problem, const LayerSearchOptions& options = {});

}  // namespace mlsr
