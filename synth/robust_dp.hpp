// Multi-layered robust dynamic programming (SPEC §6, paper §IV).
//
// For active DFA states q and layers i existing at (x̂, q):
//   T(V)(x̂,q,i) = max_(û,j) clip01( Σ_x̂' P(x̂'|x̂,û) · min_{q'∈Q⁺_εj(q, C x̂')} v(x̂',q',j) − δ_ij − s )
//   v(x̂',q',j) = 1 if q' accepting, 0 if q' is a sink, else V(x̂',q',≤j),
//   V(x̂',q',≤j) = max over layers k ≤ j existing at (x̂',q') of V(x̂',q',k) (0 if none),
// with s = probability_rounding_slack of the row (floating point, conservative)
// and V = 0 wherever a layer does not exist. j ranges over all layers
// (optimised switching) or is fixed per (i, x̂) by the LayerStructure.
//
// Two phases, both started from V ≡ 0 and monotone from below:
//  1. value iteration with T until the sup-norm change < tolerance or
//     max_iterations; the policy is the maximiser (a previous choice is kept
//     unless a candidate is strictly better; among new candidates the lowest
//     input index, then the lowest layer, wins);
//  2. evaluation of that stationary policy alone (T restricted to its choice),
//     again from V ≡ 0. Its iterates are lower bounds on the robust value of
//     the stored policy itself, whatever the stopping point: the reported
//     value. (Phase-1 iterates bound the optimum, not the extracted policy.)
// The expectations Σ_x̂' P(x̂'|x̂,û)·(…) come from the exact sparse rows, the
// separable contractions or the snapped convolution (common/*_abstraction.hpp),
// each with its own rounding slack s; the three give the same choices and ties
// for the same kernel. Gauss–Seidel (exact mode only, serial): the sweep
// updates cells in place; from V ≡ 0 its iterates also stay below the least
// fixed point of the monotone T (resp. T^μ), so every stop is sound.
// OpenMP over cells; results do not depend on the thread count.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction.hpp"
#include "common/separable_abstraction.hpp"
#include "common/snapped_abstraction.hpp"
#include "common/dfa.hpp"
#include "common/epsilon_labels.hpp"
#include "synth/layer_structure.hpp"

namespace mlsr {

struct RobustDpSettings {
  double tolerance = 1e-6;
  std::int64_t max_iterations = 10000;
  bool progress = false;  // report on stderr when a phase runs longer than ~2 s
  // Below this many cells a sweep is cheaper than waking the thread team.
  std::int64_t min_parallel_cells = 512;
  bool gauss_seidel = false;  // exact mode only (ignored by the fast modes)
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
  std::int64_t iterations = 0;             // phase 1
  bool converged = false;                  // phase 1 reached the tolerance
  double residual = 0.0;                   // last phase-1 sup-norm change
  std::int64_t evaluation_iterations = 0;  // phase 2
  bool evaluation_converged = false;
  double evaluation_residual = 0.0;
  double seconds = 0.0;

  std::int64_t index(int layer, int q, std::int64_t cell) const {
    return (static_cast<std::int64_t>(layer) * num_states + q) * num_cells + cell;
  }
};

// successors[j] = Q⁺_εj for layer j; delta is L × L (row = from-layer).
RobustDpResult robust_dynamic_program(const Abstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);
RobustDpResult robust_dynamic_program(const SeparableAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);
RobustDpResult robust_dynamic_program(const SnappedAbstraction& abstraction, const Dfa& dfa,
                                      const std::vector<EpsilonSuccessors>& successors,
                                      const Eigen::MatrixXd& delta, const LayerStructure& layers,
                                      const RobustDpSettings& settings);

}  // namespace mlsr
