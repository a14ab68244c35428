// The exact abstraction M̂ in factorised form, for models whose grid-frame A is
// diagonal (SPEC §3; docs/abstraction-modes.md).
//
// With A diagonal the mean of the successor in coordinate d, A_dd z_d + (B û + a)_d,
// depends on z_d and û only, and the noise covariance is diagonal in the grid
// frame, so P(x̂' | x̂, û) = Π_d p_d(x̂'_d | x̂_d, û) and the expectation of a
// value array v over the successors is a sequence of 1-D contractions, one per
// dimension (last first):
//     E[v](x̂, û) = Σ_{x'_1} p_1(x'_1 | x̂_1, û) … Σ_{x'_n} p_n(x'_n | x̂_n, û) v(x'),
// cost N·Σ_d w_d per input instead of N·Π_d w_d (w_d = kept factors per axis).
// The factors are the exact mode's 1-D masses (axis_factors). The exact mode keeps
// the product entries ≥ tolerance; a product p_d · Π_{e≠d} p_e ≥ tolerance needs
// p_d ≥ tolerance / Π_{e≠d} peak_e (peak_e ≥ every mass on axis e: the mass of a cell
// centred on the mean), so axis d keeps the factors above that scaled threshold
// (SeparableOptions::scaled_axis_tolerance): every entry the exact mode keeps is still
// kept, so values are ≥ the exact mode's up to rounding, and the dropped 1-D mass is
// counted in max_truncation_bound as before. Without it (abstraction.separable_threshold
// = "tolerance") axis d keeps the factors ≥ tolerance: a superset of the scaled rows
// with the same masses, so more kept mass and more work per sweep.
//
// Shared stages (SeparableOptions::share_stages): inputs whose drive (B û + a)_d agrees
// bitwise on an axis share that axis' factor rows (stored once); inputs whose rows agree
// on every axis ≥ 1 ("stage group") share the stages n−1 … 1, whose result depends on
// those rows and the values only. expectation() keeps each group's result for the value
// array it last saw (compared by content, never by address) and then runs the axis-0
// stage alone: with B = I and a 3 × 3 input grid, 3 + 9 stages per sweep instead of 9 + 9.
// The shared result is computed by the same code in the same order, so out is bitwise
// what the unshared path gives.
//
// Contract of expectation(u, values, K, out, scratch):
//   values: N × K (cell-major, K value vectors interleaved), entries in [0, 1],
//   0 at cells that are not inside X (the caller's duty: such mass leaves X);
//   out: N × K, E[v](x̂, û_u) for every cell, 0 at source cells not inside X;
//   scratch: N × K doubles (a slab: see first_row below). |out − exact expectation| ≤ slack for each entry,
//   and truncation only removes mass (≤ max_truncation_bound per row).
// Kernel: each entry is one sequential multiply-add chain over its kept factors in
// ascending order (zeros padded around them add exactly 0), computed band_block_rows outputs
// × 3 vectors of 4 lanes at a time so that every loaded value serves several outputs; the
// grouping does not change any entry, so threads and slabs give the same bits.
// No allocation except the stage cache's first use for a value count K (stage groups ×
// read cells × K doubles, plus one copy of the values); OpenMP over lines when the array
// is large. Calls on one object are serialised (a mutex guards the cache).
#pragma once

#include <cstdint>
#include <mutex>
#include <optional>
#include <vector>

#include <Eigen/Dense>

#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/model/slab_partition.hpp"

namespace mlsr {

struct SeparableOptions {
  bool scaled_axis_tolerance = false;  // keep factors ≥ tolerance / Π_{e≠d} peak_e (else, the default: ≥ tolerance)
  bool share_stages = true;           // reuse the stages n−1 … 1 across a stage group
};

// The results of the stages n−1 … 1 per stage group for the last value array seen.
// A copy starts empty (the cache belongs to one object).
class SeparableStageCache {
 public:
  SeparableStageCache() = default;
  SeparableStageCache(const SeparableStageCache&) {}
  SeparableStageCache& operator=(const SeparableStageCache&) {
    clear();
    return *this;
  }
  void clear() {
    K = 0;
    values.clear();
    partial.clear();
    valid.clear();
  }
  std::int64_t bytes() const;

  std::mutex mutex;
  int K = 0;
  std::vector<double> values;                // the value array the partial results belong to
  std::vector<std::vector<double>> partial;  // per stage group: read cells × K
  std::vector<std::uint8_t> valid;           // per stage group
};

struct SeparableAbstraction {
  Eigen::MatrixXd inputs;  // Û: inputs × m
  double tolerance = 0.0;
  int state_dim = 0;
  std::int64_t num_cells = 0;
  std::vector<int> cells;             // per dimension
  std::vector<std::int64_t> strides;  // C order
  std::vector<std::uint8_t> inside;   // per cell
  bool all_inside = true;
  // Factor row of (u, d, k): index r = row_base[u·n + d] + k into first/count/offset.
  std::vector<std::int64_t> row_base;
  std::vector<std::int32_t> first, count;
  std::vector<std::int64_t> offset;  // into masses
  std::vector<double> masses;
  // The same rows in blocks of band_block_rows consecutive outputs k, for the kernel:
  // block b of (u, d) is index block_base[u·n + d] + b; its window (the union of its
  // outputs' kept ranges) starts at source row block_first and holds band_block_rows
  // interleaved weights per row (weight of output k0 + r on row block_first + j at
  // block_offset + j·band_block_rows + r; 0 outside that output's own range).
  static constexpr int band_block_rows = 4;
  std::vector<std::int64_t> block_base;
  std::vector<std::int32_t> block_first;
  std::vector<std::int64_t> block_offset;
  std::vector<double> block_weights;
  std::vector<double> axis_tolerance;  // per dimension: the kept factors are ≥ this
  // Inputs with the same stage group share the stages n−1 … 1 (the same factor rows there).
  std::vector<std::int32_t> stage_group;  // per input
  int num_stage_groups = 0;
  bool share_stages = true;
  double max_truncated_mass = 0.0;    // max over rows of in_box − kept
  double max_truncation_bound = 0.0;  // max over rows of Σ_d dropped_d (union bound)
  double slack = 0.0;                 // rounding bound per expectation entry
  std::int64_t parallel_threshold = 1 << 14;  // N·K below which the contraction runs serially
  // A slab (docs/distributed.md): num_cells and inside cover the grid's axis-0 rows
  // [first_row, first_row + slab_rows); `values` covers the read_rows rows from
  // read_first_row (all that the slab's axis-0 factors reach) and out and scratch hold
  // workspace_cells × K. Each entry of out is bitwise that of the whole grid's contraction
  // (the same factors, the same order, the tiles of the whole grid). One process: 0, all
  // rows, 0, all rows, num_cells.
  std::int64_t first_row = 0, slab_rows = 0, read_first_row = 0, read_rows = 0, workspace_cells = 0;

  int num_inputs() const { return static_cast<int>(inputs.rows()); }
  std::int64_t factor_entries() const { return static_cast<std::int64_t>(masses.size()); }
  std::int64_t bytes() const;
  // threads: the OpenMP team (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
  void expectation(int input, const double* values, int K, double* out, double* scratch, int threads = 0) const;
  // Multiply-adds of one sweep (every input once) with K value vectors, stages shared or not.
  double sweep_multiply_adds(int K) const;
  // The multiply-adds of expectation(input) with K vectors: stage 0, and with
  // `later_stages` the stages 1 … n−1 too (a call that computes its stage group's result;
  // without share_stages every call does).
  double input_multiply_adds(int input, int K, bool later_stages) const;

 private:
  // One 1-D contraction on axis d with the factor rows of `input`.
  void contract(int d, int input, const double* source, int K, double* target, int threads) const;
  mutable SeparableStageCache cache_;
};

// True when the grid-frame A is diagonal (off-diagonal entries exactly 0).
bool is_separable(const LinearModel& model);

// The scaled factor threshold of axis d: tolerance / Π_{e≠d} peak_e.
double separable_axis_tolerance(const Grid& grid, const LinearModel& model, double tolerance, int d);

// The threshold axis d's factors are kept above under these options: the scaled one, or
// tolerance itself. The build and the work estimate both use it.
double separable_factor_threshold(const Grid& grid, const LinearModel& model, double tolerance, int d,
                                  const SeparableOptions& options);

// The number of stage groups of these inputs: distinct drives (B û + a)_d, bitwise, on the axes d ≥ 1.
int separable_stage_groups(const LinearModel& model, const Eigen::MatrixXd& inputs);

// Multiply-adds of one sweep (every input once, K value vectors) before building, at
// most: per axis w_d = min(N_d, ⌈2 t_d σ_d / g_d⌉ + 1) kept factors with Q(t_d) the axis
// threshold (separable_factor_threshold of options), and N·K·(M·w_0 + G·Σ_{d≥1} w_d)
// with G stage groups (M when not known).
double estimate_separable_work(const Grid& grid, const LinearModel& model, std::int64_t num_inputs, int stage_groups,
                               double tolerance, int value_vectors, const SeparableOptions& options = {});

// Memory of the factor tables, at most (computed before building; the widths of the
// unscaled threshold, so it bounds both thresholds).
std::int64_t estimate_separable_bytes(const Grid& grid, const LinearModel& model, std::int64_t num_inputs,
                                      double tolerance);

// Throws Error (bad input) when A is not diagonal, naming the largest
// off-diagonal entry, or when the tables exceed memory_limit_bytes.
// rows: a slab of whole axis-0 rows (all cells when absent).
SeparableAbstraction build_separable_abstraction(const LinearModel& model, const Grid& grid,
                                                 const Eigen::MatrixXd& inputs, double tolerance,
                                                 std::int64_t memory_limit_bytes,
                                                 std::optional<CellRange> rows = std::nullopt,
                                                 SeparableOptions options = {}, int threads = 0);

}  // namespace mlsr
