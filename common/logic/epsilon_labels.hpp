// Labels and ε-labels (SPEC §4): which letters occur near an output point, and
// Q⁺_ε(q, ŷ) = { τ(q, L(y)) : ‖y − ŷ‖₂ ≤ ε } for every cell and DFA state.
//
// Input: regions (closed boxes in output space ℝ^q, region k ↔ letter bit k, at
// most 16), a centre ŷ and a radius ε ≥ 0. Output: the letters L(y) of the points y
// of the closed ball, sorted and unique; points outside every region have the
// empty letter 0. Guarantees: never misses a letter (sound: more letters only
// lower values). Exact for boxes, overlapping or not, whenever the floating-point
// distance computations are exact (round numbers: the ball of radius 0.5 around
// 5.5 is [5, 6] and gets exactly the letters found there); otherwise distances
// within a relative 1e-12 of ε count as inside, so rounding can only add letters.
// Radius 0 gives exactly { L(ŷ) }. When the arrangement of the nearby boxes is
// too fine to enumerate (many boxes in high dimension) a coarser sound
// over-approximation is used.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Dense>

#include "common/logic/dfa.hpp"
#include "common/spec/problem.hpp"
#include "common/spec/relation.hpp"

namespace mlsr {

// Bit k set iff regions[k].box contains y (closed).
std::uint32_t letter_at(const Eigen::VectorXd& y, const std::vector<Region>& regions);

// The letters of the closed ball of `radius` around `center`, sorted, unique.
std::vector<std::uint32_t> letters_in_ball(const Eigen::VectorXd& center, double radius,
                                           const std::vector<Region>& regions);

// The letters of the closed box ŷ + [−radii, radii] (the box relation's output set, SPEC
// §15), with the same guarantees; in one dimension exactly letters_in_ball's.
std::vector<std::uint32_t> letters_in_box(const Eigen::VectorXd& center, const Eigen::VectorXd& radii,
                                          const std::vector<Region>& regions);
// letters_in_ball or letters_in_box for a relation's output set (common/spec/relation.hpp).
std::vector<std::uint32_t> letters_in_output_set(const Eigen::VectorXd& center, const OutputSet& set,
                                                 const std::vector<Region>& regions);

// Q⁺_ε(q, ŷ) for one ε, every cell and every DFA state.
struct EpsilonSuccessors {
  int num_states = 0;
  std::vector<std::int64_t> offsets;  // size cells*num_states+1, index cell*num_states+q
  std::vector<std::int32_t> states;   // sorted unique successor states

  std::int64_t num_cells() const {
    return num_states == 0 ? 0 : (static_cast<std::int64_t>(offsets.size()) - 1) / num_states;
  }
  std::span<const std::int32_t> at(std::int64_t cell, int q) const {
    const std::int64_t i = cell * num_states + q;
    return {states.data() + offsets[i], static_cast<std::size_t>(offsets[i + 1] - offsets[i])};
  }
};

// outputs: cells × q, row = C x̂ of the cell. dfa.ap must equal the region names
// in order. Throws Error for mismatched dimensions or names, or a negative radius.
// threads: the OpenMP team (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
EpsilonSuccessors epsilon_successors(const Dfa& dfa, const Eigen::MatrixXd& outputs, double radius,
                                     const std::vector<Region>& regions, int threads = 0);
// The same for a relation's output set C(εS) (a ball: exactly the above).
EpsilonSuccessors epsilon_successors(const Dfa& dfa, const Eigen::MatrixXd& outputs, const OutputSet& set,
                                     const std::vector<Region>& regions, int threads = 0);

}  // namespace mlsr
