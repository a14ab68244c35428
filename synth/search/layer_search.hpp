// The automatic choice of layers (SPEC §13, docs/tuning.md): for a problem with
// [layers_auto], the ε of each layer and each layer's cover.
//
// Input: a problem with layers_auto (count 1–4 or auto, objective, budget).
// Output: every evaluated configuration (ε, covers, δ table, bound, time,
// why it failed) and the winner, re-synthesised at full resolution (its
// Synthesis is the one `mlsr synth` on the written problem reproduces).
//
// Guarantee: every number the search reports as a bound is the bound of a real
// configuration: its δ come from quantify_pair (the same as quantify_layers)
// and its values from the robust DP on the problem's own abstraction. A
// configuration ranked with fewer DP sweeps, or whose DP was capped by the
// remaining budget, reports the (valid, lower) bound of that truncated DP and
// says so. The winner's synthesis is that of the problem's full settings (plus
// the cap, written into the problem when the cap was reached): re-run, or,
// when the budget is spent and the winner was evaluated exactly so, that
// evaluation's own DP (then without the interval check's gap). D is fixed once for the whole search (the
// problem's, or computed from one layer-1 self-pair, SPEC §5) and written into
// the result, so the written problem needs no search to reproduce the bound.
// A box relation (SPEC §15) fixes its w instead (written when computed); with a box or an
// interface each candidate's layers are quantified by quantify_layers itself (box pairs,
// a gain K_ij per pair for feedback "optimised", the closed loop for "given"), the
// quantifier the synthesis of the written problem uses. feedback "optimised" with the
// ellipsoid fixes K and D once (D = ρ*² X⁻¹, tight at the invariant ellipsoid's output
// radius ρ*) and is written as "given"; with [reduction]
// it is refused.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/spec/box.hpp"
#include "common/spec/problem.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/pipeline/synthesis.hpp"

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
};

struct EvaluatedConfiguration {
  int index = 0;                          // evaluation order, 0-based
  std::string stage;                      // "sweep", "single", "add", "refine", "cover", "final"
  std::vector<double> epsilon;            // decreasing
  std::vector<std::optional<Box>> cover;  // per layer, state frame; none = all of X
  Eigen::MatrixXd delta;                  // L × L (row = from-layer); 1 = infeasible pair
  bool evaluated = false;                 // a DP was run (false: refused before the DP)
  bool ranking = false;                   // DP with fewer sweeps (ranking only)
  std::int64_t max_iterations = 0;        // the DP's sweep limit (the problem's, or less: the budget's cap)
  bool capped = false;                    // max_iterations came from the remaining budget
  int reused = -1;                        // final only: the evaluation whose DP it took (no DP run again)
  std::int64_t iterations = 0;            // phase-1 sweeps done
  bool converged = false;
  double objective = 0.0;                 // what the search maximises
  double bound_at_initial_state = 0.0;    // NaN without an initial state
  double mean_bound = 0.0;                // mean over the cell centres inside X
  double seconds = 0.0;
  std::string failure;                    // empty, or why: "LMI infeasible …", "DP bound 0"
};

struct LayerSearchResult {
  Problem problem;        // the winner as an explicit problem: layers, D, abstraction method
  Synthesis synthesis;    // the winner's synthesis at full resolution
  std::vector<EvaluatedConfiguration> configurations;
  int winner = -1;        // index into configurations (the "final" entry)
  Eigen::MatrixXd D;      // state frame (what the written problem holds)
  bool D_computed = false;
  Eigen::VectorXd box;        // a box relation: the half-widths w every candidate used (grid frame)
  bool box_computed = false;  // w was computed (not given) and is written as similarity.box
  // feedback "optimised" with the ellipsoid: the gain K (state frame) fixed once, with D; the
  // tuned problem states feedback = "given" and K.
  bool gain_fixed = false;
  Eigen::MatrixXd K;
  double epsilon_low = 0.0, epsilon_high = 0.0;  // the ε range tried
  std::vector<SweepPoint> sweep;                 // the self-pair curve on that range
  double seconds = 0.0, budget_seconds = 0.0;
  bool budget_exhausted = false;
  std::string objective_name;  // "initial_state" or "mean"
};

// Throws Error (bad_input) when the problem has no layers_auto, when the
// budget cannot cover preparing and evaluating one configuration (naming
// layers_auto.budget_seconds and the time measured), and when no
// configuration is feasible (naming the ε range and each failure).
LayerSearchResult search_layers(const Problem& problem, const LayerSearchOptions& options = {});

// The TOML text of `input` with [layers_auto] replaced by the winner's
// explicit [[layers]] (ε, covers), similarity.D and abstraction.method, so
// that load → synthesize reproduces result.synthesis without the search.
std::string tuned_problem_text(const Problem& input, const LayerSearchResult& result);

}  // namespace mlsr
