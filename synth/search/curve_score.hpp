// The cheap score of a point of an ε–δ curve (relation_choice.hpp's criterion, no DP): what a
// single layer ε with self-pair δ leaves the robust DP, in [0, 1]:
//   (1 − δ)^T · κ(ε),  T the DFA's decision depth (else verify.horizon), κ(ε) the fraction of
//   the regions' widths (clipped to X's output range) left after shrinking each by the layer's
//   output radius ε·r_k on every output axis k, multiplied over regions and axes.
// Used only to order work (which variant, which single layer runs first); no bound rests on it.
#pragma once

#include <Eigen/Dense>

#include "common/spec/problem.hpp"

namespace mlsr::layer_search {

// T of the score.
int score_steps(const Problem& problem);
// κ for the output radii `radii` (one per output axis); 1 when C does not act on [state_space]
// (a [reduction]: the grid is x_r's), so that the score is (1 − δ)^T alone.
double label_kept(const Problem& problem, const Eigen::VectorXd& radii);
// (1 − δ)^T κ(ε · radii_per_unit_epsilon).
double curve_point_score(const Problem& problem, double epsilon, double delta, const Eigen::VectorXd& radii_per_unit_epsilon,
                         int steps);

}  // namespace mlsr::layer_search
