// The snapped abstraction (docs/abstraction-modes.md): a cheaper abstraction
// for any A, with its own, larger deviation set.
//
//   x̂⁺ = Π(Π(A x̂ + B û + a) + Bw ŵ),   ŵ ~ N(0, I),
// Π on the infinite lattice of the grid (so the snapped nominal point c may lie
// outside the grid). Because c is a lattice centre and the noise is diagonal in
// the grid frame, P(x̂' | c) = Π_d k_d(x̂'_d − c_d) depends on the offset only:
//   k_d(o) = Φ((o + ½) g_d / σ_d) − Φ((o − ½) g_d / σ_d),  |o| ≤ h_d,
// where h_d is the last offset with k_d(o) ≥ tolerance (the rest is dropped,
// never renormalised). One separable convolution per sweep, G = k * v on the
// lattice range of the targets (within h_d cells of the grid: farther targets have
// value 0, all their kept mass misses X), then E[v](x̂, û) = G(target(x̂, û)), a lookup.
// Deviation set: x̂⁺ − (A x̂ + B û + a + Bw ŵ) = (Π(c + Bw ŵ) − (c + Bw ŵ)) + (c − (A x̂ + B û + a))
// ∈ box[−g, g] (two roundings), so the LMIs must use the vertices of box[−g, g].
//
// Contract of convolve(values, K, out, scratch):
//   values: N × K (cell-major), in [0, 1], 0 at cells not inside X (caller's duty);
//   out, scratch: workspace_cells × K (intermediate stages may exceed the extended
//   grid when it is narrower than the grid); out = G on the first extended_num_cells rows. |G − exact| ≤ slack per entry.
// expectation lookup: target[cell·M + u] ≥ 0 indexes out (row of K), −1 means 0.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Dense>

#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/model/slab_partition.hpp"

namespace mlsr {

struct SnappedAbstraction {
  Eigen::MatrixXd inputs;  // Û: inputs × m
  double tolerance = 0.0;
  int state_dim = 0;
  std::int64_t num_cells = 0;
  std::vector<int> cells;                      // grid, per dimension
  std::vector<std::uint8_t> inside;            // per grid cell
  std::vector<int> halo;                       // h_d
  std::vector<int> extended_first;             // lattice index of extended index 0 (≥ −h_d)
  std::vector<int> extended_cells;             // ≤ N_d + 2 h_d: the range of the targets
  std::vector<std::int64_t> extended_strides;  // C order
  std::int64_t extended_num_cells = 0;
  std::int64_t workspace_cells = 0;  // ≥ extended_num_cells: the largest intermediate array of convolve
  std::vector<std::vector<double>> kernel;  // per d: k_d(o) at index o + h_d
  std::vector<std::int32_t> target;         // cells × inputs
  double max_truncation_bound = 0.0;        // Σ_d (1 − Σ_o k_d(o)), union bound
  double slack = 0.0;
  std::int64_t parallel_threshold = 1 << 14;
  // A slab (docs/distributed.md): num_cells, inside and target cover the cells
  // [first_cell, first_cell + num_cells); convolve reads the values of the read range of
  // read_cells cells from read_first (whole axis-0 rows: cells[0] is its row count, and
  // extended_first[0] is relative to its first row). G at every target of the slab is
  // bitwise that of the whole grid. One process: 0, 0, all cells.
  std::int64_t first_cell = 0, read_first = 0, read_cells = 0;

  int num_inputs() const { return static_cast<int>(inputs.rows()); }
  std::int64_t bytes() const;
  // threads: the OpenMP team (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
  void convolve(const double* values, int K, double* out, double* scratch, int threads = 0) const;
};

// Memory of the tables and of one K-vector convolution workspace (2 extended arrays).
// rows: a slab (its share of the target table; the convolution workspace counted whole).
std::int64_t estimate_snapped_bytes(const Grid& grid, const LinearModel& model, std::int64_t num_inputs,
                                    double tolerance, int K, std::optional<CellRange> rows = std::nullopt);

// Throws Error when the tables exceed memory_limit_bytes or the extended grid
// exceeds 2^31 cells.
SnappedAbstraction build_snapped_abstraction(const LinearModel& model, const Grid& grid,
                                             const Eigen::MatrixXd& inputs, double tolerance,
                                             std::int64_t memory_limit_bytes,
                                             std::optional<CellRange> rows = std::nullopt, int threads = 0);

// The deviation box of the snapped abstraction: widths 2g (box[−g, g]).
Eigen::VectorXd snapped_deviation_widths(const Grid& grid);

}  // namespace mlsr
