// Which form of the abstraction to build (docs/abstraction-modes.md).
//
// exact:     sparse rows of exact Gaussian cell masses (abstraction.hpp);
// separable: the same kernel factorised per axis, for diagonal grid-frame A
//            (separable_abstraction.hpp) — same values, no N·Π w_d storage;
// snapped:   Π(Π(nominal) + noise), one convolution per sweep, any A, deviation
//            box [−g, g] (snapped_abstraction.hpp) — cheaper, looser.
//
// Work per DP sweep, K = L × (active DFA states) value vectors (multiply-adds):
//   exact     N_inside·M·Π w_d·K                     (w_d: factors ≥ tolerance)
//   separable N·K·(M·w'_0 + G·Σ_{d≥1} w'_d)           (w'_d: factors ≥ the axis threshold
//             chosen by abstraction.separable_threshold, G stage groups;
//             estimate_separable_work)
//   snapped   N_ext·Σ(2h_d+1)·K + N·M·K;
//   block     N·K·Σ_b G_b·r_b·ℓ_b                      (G_b stage keys of block b, r_b ≤
//             Π_{d∈b} w_d entries per row, ℓ_b the share of the terms zero skipping keeps,
//             from live_cells; estimate_block_abstraction's expected_work).
// Seconds per sweep = work × the mode's measured seconds per multiply-add (one thread,
// whole DP sweeps including the candidate fold; docs/abstraction-modes.md, "auto").
// auto (the default) takes the cheaper tight mode (exact when it fits in memory;
// separable when A is diagonal and n ≥ 2 — in 1-D it is the exact rows in another layout),
// when that costs at most auto_sweep_seconds per sweep; else snapped. The block mode (A
// block-diagonal with ≥ 2 blocks, one of them ≥ 2-D; allowed unless abstraction.auto_block
// = false) is a tight mode too: it is taken when it fits, is cheaper than the tight mode
// above (or that one is refused) and its DP costs at most auto_dp_seconds in all
// (expected_sweeps × its seconds per sweep, expected_dp_sweeps).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/logic/dfa.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "common/abstraction/separable_abstraction.hpp"

namespace mlsr {

// Measured seconds per multiply-add of a whole DP sweep, one thread (AMD EPYC, AVX-512):
// exact on package delivery 100² (79.5 ms for 4.93e8), separable and snapped on
// package_delivery_400 (94 ms for 7.9e8; 58 ms for 3.42e8).
inline constexpr double exact_seconds_per_multiply_add = 1.6e-10;
inline constexpr double separable_seconds_per_multiply_add = 1.2e-10;
inline constexpr double snapped_seconds_per_multiply_add = 1.7e-10;
inline constexpr double block_seconds_per_multiply_add = 1.6e-10;
// The most a sweep of the tight abstraction may cost before auto falls back to snapped
// (≈ 100 s of DP for 400 sweeps).
inline constexpr double auto_sweep_seconds = 0.25;
// The block mode's budget for the whole DP (≈ 400 sweeps of auto_sweep_seconds).
inline constexpr double auto_dp_seconds = 100.0;
inline constexpr std::int64_t auto_cyclic_sweeps = 400;

struct AbstractionChoice {
  AbstractionMethod method = AbstractionMethod::exact;  // never automatic
  std::string reason;                                   // one line, for logs and reports
  double exact_work = 0, separable_work = 0, snapped_work = 0;  // per sweep (separable: 0 if not applicable)
  double exact_seconds = 0, separable_seconds = 0, snapped_seconds = 0;  // work × seconds per multiply-add
  bool exact_fits = true;
  // The block mode (block_applies: ≥ 2 blocks, one ≥ 2-D; with the input points only).
  bool block_applies = false, block_fits = false;
  // block_work: the estimate with zeros skipped (BlockEstimate::expected_work; = the
  // structure's count block_structure_work when the live cells are not given).
  double block_work = 0, block_seconds = 0, block_structure_work = 0;
  std::int64_t expected_sweeps = auto_cyclic_sweeps;  // of the DP, for the block mode's budget
  std::string blocks;                                  // blocks_text of the model's blocks
  // The separable options the estimate assumed; the synthesis builds with them.
  SeparableOptions separable;
};

const char* abstraction_method_name(AbstractionMethod method);
// "scaled" | "tolerance" (abstraction.separable_threshold) of these options.
const char* separable_threshold_name(const SeparableOptions& options);
// The separable options of a problem (abstraction.separable_threshold).
SeparableOptions problem_separable_options(const Problem& problem);

// stage_groups: the separable stage groups of the inputs (separable_stage_groups), or 0
// when unknown (then every input is its own group: an upper estimate). separable: the
// options the separable mode would be built with (its factor threshold sets its work).
AbstractionChoice choose_abstraction_method(AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                                            std::int64_t num_inputs, double tolerance, int value_vectors,
                                            std::int64_t memory_limit_bytes, int stage_groups = 0,
                                            const SeparableOptions& separable = {});
// The same with the input points themselves (the stage groups counted exactly), and the
// block mode considered (allow_block false: auto never picks it; expected_sweeps: of the
// DP, expected_dp_sweeps; 0: auto_cyclic_sweeps).
AbstractionChoice choose_abstraction_method(AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                                            const Eigen::MatrixXd& inputs, double tolerance, int value_vectors,
                                            std::int64_t memory_limit_bytes, const SeparableOptions& separable = {},
                                            bool allow_block = true, std::int64_t expected_sweeps = 0,
                                            const std::vector<std::uint8_t>* live_cells = nullptr);

// The cells where a DP's values can be non-zero (the block mode skips the others' terms,
// common/abstraction/block_stage.hpp): inside X, and some active DFA state's successor on the letter of
// the cell centre's output is not the sink. The ε-labels move the regions' edges by ε; this
// is for estimates only.
// threads: the OpenMP team (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
std::vector<std::uint8_t> live_cells(const std::vector<Region>& regions, const LinearModel& model, const Grid& grid,
                                     const Dfa& dfa, int threads = 0);

// The sweeps a DP of this DFA is expected to take: with a cycle among the active states
// auto_cyclic_sweeps; else the values are exact after the longest chain of active states,
// so 2·(chain + 2) (the value iteration and the interval check, each with its last sweep).
std::int64_t expected_dp_sweeps(const Dfa& dfa);

}  // namespace mlsr
