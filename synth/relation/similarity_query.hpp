// Queries built on quantify_pair (SPEC §5): the inverse query and the ε sweep.
//
// Inverse query: given ε_i and a target δ, the smallest ε_j (= α ε_i) whose
// pair (i, j) has δ_ij ≤ target, by bisection on α. r_ij is non-increasing in
// α (a larger target set only relaxes the contraction LMI), so bisection is
// valid; the returned ε_j is on the feasible side of the final bracket and its
// pair has passed check_pair, so δ ≤ target holds for it. D is fixed.
//
// Sweep: the self-pair δ(ε) for a list of ε (a single layer), for the
// trade-off plot. D is the given one, or computed per ε from that self-pair
// (what quantify_layers would use for a single layer with that ε). With shape = box:
// the box pair with box_widths (similarity_box.hpp). The inverse query is the ellipsoid's.
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "synth/relation/similarity.hpp"

namespace mlsr {

struct InverseQueryResult {
  double epsilon_to = 0.0;  // the smallest ε_j found (within relative_tolerance)
  PairSimilarity pair;      // the certified pair (ε_i → ε_j), pair.delta ≤ target
  int bisection_steps = 0;
};

// Throws mlsr::Error (bad_input) when target_delta is not in (0, 1), or when no
// α up to 1e6 reaches the target.
InverseQueryResult smallest_epsilon_for_delta(const SimilarityInput& system,
                                              const Eigen::MatrixXd& D, double epsilon_from,
                                              double target_delta,
                                              double relative_tolerance = 1e-4);

struct SweepPoint {
  double epsilon = 0.0;
  bool feasible = false;
  double delta = 1.0;  // 1 when infeasible
  double r = 0.0;      // +∞ when infeasible
  double lambda = 0.0;
  Eigen::MatrixXd D;   // the D used at this ε
};

// ε values evenly spaced on [minimum, maximum] (points ≥ 2; 1 gives minimum).
std::vector<double> sweep_epsilons(double minimum, double maximum, int points);

// Uses system.A, Bw, C, cell_widths, lambda_grid and system.D (if given).
// An ε for which no D can be computed is reported infeasible, not thrown. With an interface
// (system.feedback ≠ none) each ε is quantified through it (quantify_layers), as the synthesis does.
std::vector<SweepPoint> sweep_self_pair(const SimilarityInput& system,
                                        const std::vector<double>& epsilons);

}  // namespace mlsr
