// The automatic relation (SPEC §16): `[similarity] shape = "auto"` and `[interface] feedback =
// "auto"` resolved before any DP, by a cheap deterministic criterion that is reported.
//
// Input: a problem with [[layers]], no [reduction] (the parser refuses "auto" otherwise), its
// grid-frame model and grid, and the abstraction method (its deviation set: ±g/2, snapped ±g).
// Candidates: shape ∈ {ellipsoid, box} where the shape is "auto" (else the named one) ×
// interface ∈ {none, optimised with margin f·(half the input range), f ∈ relation_margin_fractions
// (or the given margin)} where feedback is "auto" (else the named one). Each candidate's layers
// are quantified with quantify_layers (the quantifier the synthesis uses); a candidate whose
// quantification throws, or whose every self-pair is infeasible, is dropped with its reason.
// Score (what the DP will see, in [0, 1]): max over layers i of (1 − δ_ii)^T · κ_i, where
//   T = the DFA's decision depth when it is bounded, else verify.horizon (the horizon the
//       guarantee is checked on): the steps over which a policy staying in layer i pays δ_ii;
//   κ_i = Π over the regions and output axes of the fraction of the region's width (clipped to
//       the output range of X) left after shrinking it by the layer's output set C(ε_i S) on each
//       side (the ε-labels' shrink: a ball of radius ε_i, a box of radii ε_i Σ_l |C_kl| w_l).
// Choice: the simplest candidate within relation_score_tie of the best score, simplest = no
// feedback before feedback, a smaller margin (more of U left to Û) before a larger, the
// ellipsoid (the paper's) before the box. The score does not see the input authority a margin
// takes from Û; the tie rule is what spends it only where it buys a better score.
// Guarantee: none is needed here — the chosen relation is quantified again by the synthesis and
// every bound rests on that; the choice only decides which explicit relation is used.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction_choice.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"

namespace mlsr {

inline constexpr double relation_margin_fractions[] = {0.1, 0.3, 0.6, 0.9};
inline constexpr double relation_score_tie = 0.01;

struct RelationCandidate {
  RelationShape shape = RelationShape::ellipsoid;
  FeedbackMode feedback = FeedbackMode::none;
  Eigen::VectorXd margin;        // with feedback (per input axis), empty without
  bool feasible = false;         // quantified, some self-pair δ_ii < 1
  std::string failure;           // why dropped (when not feasible)
  Eigen::VectorXd self_delta;    // δ_ii per layer (1 where infeasible)
  Eigen::VectorXd label_kept;    // κ_i per layer
  int best_layer = 0;            // the layer i of the score (0-based)
  double score = 0.0;            // 0 when not feasible
  std::string verdict;           // "chosen", or why it lost / failed
};

struct RelationChoice {
  bool shape_auto = false, feedback_auto = false;
  int steps = 0;                  // T of the score
  std::string steps_reason;       // "decision depth" or "verify.horizon"
  std::vector<RelationCandidate> candidates;
  int chosen = -1;                // index into candidates
  std::string reason;             // one line: what was chosen and why
  double seconds = 0.0;           // the choice's wall time (set by the pipeline)
  const RelationCandidate& winner() const { return candidates.at(static_cast<size_t>(chosen)); }
};

// Whether the problem leaves its shape or its interface to mlsr.
bool relation_is_auto(const Problem& problem);

// The choice (see above). Throws Error naming the keys when no candidate is feasible.
RelationChoice choose_relation(const Problem& problem, const LinearModel& model, const Grid& grid,
                               AbstractionMethod method);

// The problem with the candidate's explicit relation: the shape, the interface (none, or
// optimised with its margin: Û's box = U shrunk by it, as the parser does), "auto" cleared.
Problem with_relation(const Problem& problem, const RelationCandidate& candidate);

// "box, feedback optimised (margin 0.3 0.3)" and the like.
std::string relation_candidate_text(const RelationCandidate& candidate);

}  // namespace mlsr
