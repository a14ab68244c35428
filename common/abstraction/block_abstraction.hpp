// The exact abstraction M̂ in block form, for models whose grid-frame A (and noise
// covariance) is block-diagonal after a permutation of the coordinates (SPEC §3;
// docs/abstraction-modes.md, "block").
//
// Blocks: the connected components of the graph on the coordinates with an edge i — j
// when A(i, j), A(j, i) or the covariance (i, j) is not 0 (find_blocks). In the grid frame
// the noise is diagonal, so with the coordinates of block b written z_b the successor mean
// A_bb z_b + (B û + a)_b depends on z_b and û only and
//     P(x̂' | x̂, û) = Π_b P_b(x̂'_b | x̂_b, û),
// P_b the exact mode's cell masses on the block's own sub-grid (built by
// build_abstraction on that sub-grid, so its rows, truncation and truncation bound are
// the exact mode's: 1-D factors ≥ tolerance, then product entries ≥ tolerance). Separable
// is the case of 1-D blocks, exact the case of one block.
//
// Sharing: block b's rows depend on û only through its drive (B û + a)_b; the inputs with
// the same drive bitwise share them (drive_index). The expectation of a value array v is a
// chain of block contractions, the last block first:
//     E[v](x̂, û) = Σ_{x'_0} P_0(x'_0 | x̂_0, û) … Σ_{x'_{B−1}} P_{B−1}(x'_{B−1} | x̂_{B−1}, û) v(x'),
// so the partial result after the blocks B−1 … b depends on the drives of those blocks
// only: inputs with the same drives there ("stage key" of b) share it. expectation() keeps
// the partial results of the keys shared by ≥ 2 inputs for the value array it last saw
// (compared by content, never by address) and starts each input at its deepest kept one.
//
// Truncation: every entry the exact mode keeps (a product of block entries ≥ tolerance,
// each block entry then ≥ tolerance) is kept, so the values are ≥ the exact mode's up to
// rounding; per row (cell, û) the dropped mass is ≤ Σ_b bound_b (Π in_b − Π kept_b ≤
// Σ_b (in_b − kept_b)), reported in max_truncation_bound.
// Rounding: stage b sums ≤ w_b weights of |b| factors each; slack =
// contraction_rounding_slack(w, |b|) (common/core/rounding_slack.hpp).
//
// Zero skipping (skip_zeros, the default): the value vectors that are 0 everywhere are left
// out of the contraction's lanes, and each stage skips the source states that are 0
// (common/abstraction/block_stage.hpp). Values ≥ 0 and masses ≥ 0 make both exact: the results are the
// bits of the every-term kernel (skip_zeros = false). multiply_adds_done() counts the work.
//
// Contract of expectation(u, values, K, out, scratch) (as the separable mode's):
//   values: N × K (cell-major, K vectors interleaved), entries in [0, 1], 0 at cells not
//   inside X; out: N × K, E[v](x̂, û_u), 0 at source cells not inside X; scratch unused
//   (the work arrays are the object's own: 3·N·K doubles plus the shared partial results,
//   allocated on the first call for a K). |out − exact expectation| ≤ slack. Calls on one
//   object are serialised (a mutex guards the work arrays).
//
// A slab (docs/distributed.md): axis 0 is the first coordinate of block 0, so it is the most
// significant digit of both the C order and the block-major order, and a range of whole
// axis-0 rows is the same index range in both. The block rows are kept whole on every rank
// (they are per block, small); the slab's object covers the cells [first_cell, first_cell +
// num_cells) (out, inside) and reads `values` on the cells [read_first, read_first +
// read_cells): the whole axis-0 rows that block 0's rows of the slab reach, and the slab.
// The stages b ≥ 1 run on the read rows' lines, the last one (block 0) writes the slab's rows
// only (block_stage.hpp, BlockStageShape); each entry of out is bitwise the whole grid's.
#pragma once

#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/model/slab_partition.hpp"

namespace mlsr {

// The blocks of coordinates: connected components of the dependency graph of A and of
// `covariance` (both n × n; entries compared with 0 exactly). Each block lists its
// coordinates ascending; blocks are ordered by their first coordinate.
std::vector<std::vector<int>> find_blocks(const Eigen::MatrixXd& A, const Eigen::MatrixXd& covariance);
// The blocks of a grid-frame model (A and diag(noise_std²)).
std::vector<std::vector<int>> model_blocks(const LinearModel& model);
// "{x1, x3} {x2, x4}" (1-based coordinates, as in the problem file).
std::string blocks_text(const std::vector<std::vector<int>>& blocks);

// Before building: per block, its sub-grid's cell count, the exact mode's size bound of its
// rows (estimate_abstraction_size with the distinct drives as inputs), a bound of the
// entries per row (row_bound: the offsets whose per-coordinate mass bounds multiply to
// ≥ tolerance; ≤ Π_{d∈b} w_d), and the sweep's work with K value vectors (each stage once
// per distinct stage key: N·K·row_bound per run).
struct BlockEstimate {
  std::vector<std::vector<int>> blocks;
  std::vector<std::int64_t> block_cells, block_drives, stage_keys;
  std::vector<AbstractionSize> sizes;
  std::vector<double> row_bound;
  std::int64_t bytes = 0;   // the block rows plus the work arrays for K vectors (whole grid)
  int work_arrays = 0;      // the work's arrays of cells × K doubles (values, ping, pong, shared keys)
  int value_vectors = 1;    // K
  // The work arrays over `cells` cells (a slab: its read cells) with K vectors.
  std::int64_t work_bytes(std::int64_t cells) const;
  double work = 0.0;        // multiply-adds per sweep, at most (every term, no zero skipped)
  // With live cells given: per block the share of its stage's terms that zero skipping keeps
  // (live_stage_fraction in the .cpp), and the work with them: the estimate auto uses.
  // Without: empty, and expected_work = work.
  std::vector<double> live_fraction;
  double expected_work = 0.0;
  int largest_block = 0;    // index of the block with the largest row tables
};
// live_cells (optional, one flag per cell): the cells where a DP's values can be non-zero
// (live_cells in common/abstraction/abstraction_choice.hpp).
BlockEstimate estimate_block_abstraction(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                                         double tolerance, int value_vectors,
                                         const std::vector<std::uint8_t>* live_cells = nullptr);

struct BlockAbstraction {
  Eigen::MatrixXd inputs;  // Û: inputs × m
  double tolerance = 0.0;
  std::int64_t num_cells = 0;   // the cells of out (a slab's; one process: grid_cells)
  std::int64_t grid_cells = 0;  // the whole grid's cells
  // The slab's first cell and the cells `values` covers (one process: 0, 0, grid_cells).
  std::int64_t first_cell = 0, read_first = 0, read_cells = 0;
  std::vector<std::vector<int>> blocks;
  std::vector<std::int64_t> block_cells;  // S_b
  // Block-major order: index Σ_b s_b·Π_{c>b} S_c with s_b the C-order index over the
  // block's coordinates. block_index[c] is the block-major index of the read cell
  // read_first + c, minus read_first (empty: the identity, when the blocks are consecutive
  // coordinates in order).
  std::vector<std::int64_t> block_index;
  std::vector<std::uint8_t> inside;  // per cell of out
  bool all_inside = true;
  // rows[b]: the exact abstraction of block b on its sub-grid, one matrix per distinct drive.
  std::vector<Abstraction> rows;
  std::vector<std::vector<std::int32_t>> drive_index;  // [b][u]: the drive of input u on block b
  std::vector<std::vector<std::int32_t>> stage_key;    // [b][u]: distinct (drive_b, …, drive_{B−1})
  std::vector<std::vector<std::uint8_t>> key_shared;   // [b][key]: ≥ 2 inputs have it (kept, b ≥ 1)
  double max_truncated_mass = 0.0;    // max over rows of Σ_b truncated_b (≥ the row's own)
  double max_truncation_bound = 0.0;  // max over rows of Σ_b bound_b
  double slack = 0.0;
  std::int64_t parallel_threshold = 1 << 14;  // N·K below which the contraction runs serially
  std::int64_t workspace_cells = 0;           // num_cells (the DP's buffers)
  // Skip zero values (common/abstraction/block_stage.hpp) and zero value vectors: the same bits, less
  // work. false: every term of every vector (the reference the tests compare with).
  bool skip_zeros = true;

  int num_inputs() const { return static_cast<int>(inputs.rows()); }
  int num_blocks() const { return static_cast<int>(blocks.size()); }
  std::int64_t stored_entries() const;
  std::int64_t bytes() const;  // the block rows and the index (not the work arrays)
  std::int64_t work_bytes(int K) const;  // the work arrays for K vectors (over the read cells)
  // threads: the OpenMP team (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
  // unchanged: the caller guarantees that `values` holds what it held at the previous call
  // on this object (a sweep's inputs after the first read one unchanged array), so the
  // content comparison of the kept partial results is skipped (110 MB read per call on bas4d).
  void expectation(int input, const double* values, int K, double* out, double* scratch, int threads = 0,
                   bool unchanged = false) const;
  // Multiply-adds of one sweep (every input once) with K vectors, the shared stages once,
  // no zero skipped, on the whole grid: the structure's figure (an upper bound of what a
  // one-process sweep does; the same on every rank of a distributed run).
  double sweep_multiply_adds(int K) const;
  // The multiply-adds expectation() has done on this object so far, and on the object it
  // was copied from before (zeros skipped; the same for any thread count).
  double multiply_adds_done() const;
  // After the DP: frees the work arrays (their next use allocates them again) and sets the
  // count of multiply_adds_done to `done` (a distributed run: the sum over the ranks).
  void release_work(std::int64_t done);

 private:
  struct Work {
    void clear() {
      K = 0;
      valid_values = false;
      lanes = 0;
      lane_of.clear();
      values.clear();
      ping.clear();
      pong.clear();
      partial.clear();
      valid.clear();
      ping_zero = pong_zero = {};
    }
    // Per ping/pong buffer, the zero_jobs flags (block_stage.hpp) of the stage that wrote it
    // last: valid for that stage b and lane count (its job numbering) only.
    struct ZeroJobs {
      int stage = -1, lanes = -1;
      std::vector<std::uint8_t> flags;
    };
    std::mutex mutex;
    int K = 0;
    bool valid_values = false;
    int lanes = 0;                // the value vectors kept (the non-zero ones)
    std::vector<int> lane_of;     // [k]: the lane of vector k, or −1 (all zero)
    std::vector<double> values;   // block-major copy of the value array last seen, its lanes only
    std::vector<double> ping, pong;
    std::vector<std::vector<std::vector<double>>> partial;  // [b][key] (shared keys only)
    std::vector<std::vector<std::uint8_t>> valid;           // [b][key]
    ZeroJobs ping_zero, pong_zero;
  };
  struct WorkHandle {  // a copy of the abstraction starts with empty work arrays (and the count so far)
    WorkHandle() = default;
    WorkHandle(const WorkHandle& other) : multiply_adds(other.multiply_adds) {}
    WorkHandle& operator=(const WorkHandle& other) {
      work.clear();
      multiply_adds = other.multiply_adds;
      return *this;
    }
    Work work;
    std::int64_t multiply_adds = 0;  // done by expectation(), guarded by work.mutex
  };
  void allocate_work(int K) const;
  bool same_values(const double* values, int K, int threads) const;
  void prepare(const double* values, int K, int threads, bool unchanged) const;
  std::int64_t contract(int b, int drive, const double* source, int lanes, double* target, int threads,
                        Work::ZeroJobs* zero) const;
  mutable WorkHandle handle_;
};

// Throws Error (bad input) when the model has one block (then "exact" is the same thing)
// or a block's rows do not fit in memory_limit_bytes (naming the block, its cells and size).
// rows: a slab of whole axis-0 rows (all cells when absent).
BlockAbstraction build_block_abstraction(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                                         double tolerance, std::int64_t memory_limit_bytes,
                                         std::optional<CellRange> rows = std::nullopt, int threads = 0);

}  // namespace mlsr
