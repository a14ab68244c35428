// The finite abstraction M̂ (SPEC §3): for every abstract input û and cell x̂,
// the sub-stochastic row P(· | x̂, û) of exact Gaussian cell masses of
// N(A x̂ + B û + a, diag(noise_std²)) in the grid frame.
//
// Guarantees, per row (cell, input):
//   kept + truncated_mass + outside_mass = 1 (up to rounding, ~1e-15);
//   outside_mass: mass leaving the grid box, or reaching a cell not inside X;
//   truncated_mass: mass dropped by truncation (1-D factors below the
//   tolerance, then product entries below it) — never renormalised, so it
//   counts as failure (value 0), which is conservative;
//   truncated_mass ≤ truncation_bound (union bound over dimensions plus the
//   dropped entries), the bound reported to users.
// Rows of cells that are not inside X are empty (outside_mass = 1).
// Floating point: a row's expectation Σ P̃ v errs by at most
// rounding_slack(row nonzeros, n) (common/core/rounding_slack.hpp), which the DP subtracts.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/model/slab_partition.hpp"

namespace mlsr {

// Rows = cells x̂, columns = successor cells x̂'; one matrix per abstract input.
using TransitionMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor, std::int32_t>;

struct Abstraction {
  Eigen::MatrixXd inputs;                     // Û: inputs × m
  std::vector<TransitionMatrix> transitions;  // per input
  Eigen::MatrixXd outside_mass;               // cells × inputs
  Eigen::MatrixXd truncated_mass;             // cells × inputs
  Eigen::MatrixXd truncation_bound;           // cells × inputs
  double tolerance = 0.0;
  int state_dim = 0;  // n: factors per entry, for the rounding slack
  // A slab (docs/distributed.md): the rows are the cells [first_cell, first_cell + rows) and
  // a column c is the cell column_offset + c, within the read range of read_cells cells.
  // One process: 0, 0 and all cells.
  std::int64_t first_cell = 0, column_offset = 0, read_cells = 0;

  std::int64_t num_cells() const { return outside_mass.rows(); }
  int num_inputs() const { return static_cast<int>(transitions.size()); }
  std::int64_t nonzeros() const;
  std::int64_t bytes() const;  // the tables held: the sparse rows, the per-cell masses and the inputs
  double max_truncated_mass() const { return truncated_mass.size() ? truncated_mass.maxCoeff() : 0.0; }
  double max_truncation_bound() const { return truncation_bound.size() ? truncation_bound.maxCoeff() : 0.0; }
};

struct AbstractionSize {
  std::int64_t cells = 0;
  std::int64_t inside_cells = 0;
  std::int64_t inputs = 0;
  std::vector<std::int64_t> max_factors;  // per dimension: 1-D cell masses ≥ tolerance, at most
  std::int64_t nonzeros_bound = 0;        // ≤ inside_cells · inputs · Π max_factors
  std::int64_t bytes_bound = 0;           // memory of the abstraction, at most
};

// Computed before anything large is allocated (no abstraction is built).
// rows: the slab to build (all cells when absent).
AbstractionSize estimate_abstraction_size(const Grid& grid, const LinearModel& model,
                                          std::int64_t num_inputs, double tolerance,
                                          std::optional<CellRange> rows = std::nullopt);

// Builds M̂ (with `rows`: only the rows of that slab, the memory bound being the slab's;
// the rows are bitwise those of the whole build). Refuses (Error naming the numbers) when the size bound exceeds
// memory_limit_bytes. Uses OpenMP over rows; the result does not depend on
// the thread count.
// threads: the OpenMP team (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
Abstraction build_abstraction(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                              double tolerance, std::int64_t memory_limit_bytes,
                              std::optional<CellRange> rows = std::nullopt, int threads = 0);

}  // namespace mlsr
