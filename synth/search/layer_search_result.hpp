// The layer search's report (layer_search.hpp): every configuration it evaluated, in order,
// and the winner as an explicit problem with its synthesis.
//
// Each EvaluatedConfiguration is a real configuration: its δ table is the one its DP used, its
// bounds those of that DP (a ranking or budget-capped DP's valid, lower bound, flagged by
// `ranking` / `capped`); refused ones carry `failure` and no DP. `winner` is the "final" row;
// `problem` with D (or a computed box, or the fixed gain K) reproduces `synthesis` without a
// search (tuned_problem.hpp writes it).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/spec/box.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/relation/similarity_query.hpp"

namespace mlsr {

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
  // Early stop (early_stop.cpp): the probe's certified upper bound of the objective (NaN when
  // no probe ran or its interval check did not pass); stopped_early: dropped on it (objective
  // and bounds are then the probe's lower ones). sweeps: every DP sweep run for this row
  // (probe, its interval check, the full DP); resumed_sweeps: the probe's phase-1 sweeps the
  // full DP resumed from instead of repeating them (not in sweeps twice).
  double upper_objective = 0.0;
  bool stopped_early = false;
  std::int64_t sweeps = 0, resumed_sweeps = 0;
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
  std::int64_t total_sweeps = 0;  // every DP sweep of the search (its cost, deterministic)
  // Every single-layer candidate was stopped early below options.stop_below, or the best
  // single layer (a full DP) was below options.abandon_below_single: the search ended there
  // (no covers, no final; winner −1, synthesis empty); abandoned_reason says which.
  bool abandoned = false;
  std::string abandoned_reason;
  double best_single = 0.0;  // the best full (not ranking, not stopped) single layer's objective
};

}  // namespace mlsr
