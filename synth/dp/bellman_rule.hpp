// The Bellman operator's choice rule at one slot (SPEC §6; internal to synth/dp/): the value
// of a candidate (û, j), clip01(expectation − cost) with cost = δ_ij + rounding slack +
// cost_floor (common/core/rounding_slack.hpp; the upper operator gives slack and floor back),
// and the tie-break that picks the slot's choice. fold_candidates applies both to one cell and
// one input for the kernels that fold input by input (exact rows, separable, block); the
// snapped kernel applies the same rule with its state in locals (sweep_snapped.cpp).
// Inline: these run in the kernels' innermost loops.
#pragma once

#include <algorithm>
#include <cstdint>

#include <Eigen/Dense>

#include "common/core/rounding_slack.hpp"
#include "synth/dp/dp_workspace.hpp"
#include "synth/dp/layer_structure.hpp"

namespace mlsr {
namespace dp {

// The value of one candidate (û, j): clip01(expectation − cost), cost = δ_ij + rounding
// slack + cost_floor (common/core/rounding_slack.hpp).
inline double candidate_value(double expectation, double cost) { return std::clamp(expectation - cost, 0.0, 1.0); }

// The value of a slot's stored choice in `evaluate` mode: candidate_value, or in a linear
// sweep of a policy step the unclamped linear or affine part (Workspace::linear).
inline double evaluated_value(const Workspace& w, size_t slot, double expectation, double cost) {
  if (!w.linear) return candidate_value(expectation, cost);
  if (w.frozen[slot]) return 0.0;
  if (w.unit) return expectation + 1.0;
  return w.affine ? expectation - cost - w.margin : expectation;
}

// The tie-break rule of the choice (û, j) (SPEC §6), the only implementation (the layer
// after a step has its own, common/files/best_layer.hpp): candidates are offered in
// input-then-layer order; one replaces the running best when it is strictly better,
// or when it equals it and is the incumbent (the choice before this sweep) — so the
// previous choice wins ties and otherwise the lowest (û, j) does.
inline bool candidate_wins(double candidate, double best, bool incumbent) {
  return candidate > best || (incumbent && candidate == best);
}

// The candidate (u, j) with value c becomes the slot's choice when it wins over the running best
// (candidate_wins: the tie-break of the fold, exact and zero-expectation paths alike).
inline void take_if_wins(Workspace& w, size_t slot, double c, bool incumbent, int u, int j, double& best) {
  if (!candidate_wins(c, best, incumbent)) return;
  best = c;
  w.V_next[slot] = c;
  w.choice_input[slot] = u;
  w.choice_layer[slot] = j;
}

// Folds the candidates of input u at one cell into V_next and the choices.
// acc: L × A expectations (nullptr: all 0); best: L × A running maxima of
// this sweep (phase 1 only). Phase 2 (`evaluate`) only evaluates the stored choice.
inline void fold_candidates(Workspace& w, std::int64_t cell, int u, const double* acc, double slack,
                            const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate,
                            double* best) {
  const std::int64_t base = w.at(cell, 0, 0);
  for (int i = 0; i < w.L; ++i) {
    for (int a = 0; a < w.A; ++a) {
      const auto slot = static_cast<size_t>(base + i * w.A + a);
      if (!w.present[slot]) continue;
      auto candidate = [&](int j) {
        const double e = acc ? acc[j * w.A + a] : 0.0;
        return candidate_value(e, delta(i, j) + slack);
      };
      if (evaluate) {
        if (w.choice_input[slot] == u) {
          const int j = w.choice_layer[slot];
          w.V_next[slot] = evaluated_value(w, slot, acc ? acc[j * w.A + a] : 0.0, delta(i, j) + slack);
        }
        continue;
      }
      auto consider = [&](int j) {
        const double c = candidate(j);
        const bool incumbent = w.previous_input[slot] == u && w.previous_layer[slot] == j;
        take_if_wins(w, slot, c, incumbent, u, j, best[i * w.A + a]);
      };
      const SwitchTargets switching = switch_targets(layers, i, cell);
      for (int j = switching.first; j < switching.end; ++j) consider(j);
    }
  }
}

// fold_candidates for an input u after the sweep's first (phase 1) whose expectations at
// the cell are all 0 (acc nullptr or every lane ±0): the same result with one test per slot.
// Why it holds: candidate_value is non-decreasing in the expectation and every expectation is
// ≥ 0, so each of u's candidates is ≤ the first input's candidate for the same j, which the
// running best already holds; u can only win a tie as the incumbent (candidate_wins), so only
// the slots whose previous choice is (u, j), j in the switching range, are looked at.
// (A bas4d sweep folds 15 inputs at 1.96 M cells; most cells' expectations are 0.)
inline void fold_zero_candidates(Workspace& w, std::int64_t cell, int u, double slack, const Eigen::MatrixXd& delta,
                                 const LayerStructure& layers, double* best) {
  const std::int64_t base = w.at(cell, 0, 0);
  for (int i = 0; i < w.L; ++i) {
    for (int a = 0; a < w.A; ++a) {
      const auto slot = static_cast<size_t>(base + i * w.A + a);
      if (w.previous_input[slot] != u || !w.present[slot]) continue;
      const int j = w.previous_layer[slot];
      const SwitchTargets switching = switch_targets(layers, i, cell);
      if (j < switching.first || j >= switching.end) continue;
      take_if_wins(w, slot, candidate_value(0.0, delta(i, j) + slack), true, u, j, best[i * w.A + a]);
    }
  }
}

// Whether every one of the `count` expectations is 0 (either sign).
inline bool all_zero(const double* acc, int count) {
  bool zero = true;
  for (int k = 0; k < count; ++k) zero = zero && acc[k] == 0.0;
  return zero;
}

// The cost of a row besides δ_ij: its rounding slack and the floor that makes c_min > 0
// (lower operator T̃). For the upper operator T̂ both are given back: the expectation is
// rounded up by its slack, and the floor covers the rounding of the subtraction itself,
// so that T̂ ≥ T_δ (docs/solver.md).
inline double row_cost(const Workspace& w, double slack) { return w.upper ? -(slack + cost_floor) : slack + cost_floor; }

}  // namespace dp
}  // namespace mlsr
