#include "common/abstraction/snapped_abstraction.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/abstraction/abstraction.hpp"
#include "common/core/error.hpp"
#include "common/model/gaussian.hpp"
#include "common/core/memory.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/abstraction/weighted_rows.hpp"
#include "common/core/thread_count.hpp"

namespace mlsr {
namespace {

// k(o) for o ≥ 0 (the kernel is symmetric): mass of N(0, 1) over [(o − ½) g/σ, (o + ½) g/σ].
double kernel_mass(int o, double ratio) {
  return normal_interval_mass((o - 0.5) * ratio, (o + 0.5) * ratio);
}

int kernel_halo(double ratio, double tolerance, int cells) {
  const int cap = 2 * cells + 2;  // wider offsets only reach targets far outside the grid
  int h = 0;
  while (h < cap && kernel_mass(h + 1, ratio) >= tolerance && kernel_mass(h + 1, ratio) > 0.0) ++h;
  return h;
}

}  // namespace

std::int64_t SnappedAbstraction::bytes() const {
  std::int64_t b = static_cast<std::int64_t>(target.size() * sizeof(std::int32_t));
  for (const auto& k : kernel) b += static_cast<std::int64_t>(k.size() * sizeof(double));
  return b;
}

Eigen::VectorXd snapped_deviation_widths(const Grid& grid) { return 2.0 * grid.widths; }

std::int64_t estimate_snapped_bytes(const Grid& grid, const LinearModel& model, std::int64_t num_inputs,
                                    double tolerance, int K, std::optional<CellRange> rows) {
  double extended = 1.0;
  for (int d = 0; d < grid.dim(); ++d)
    extended *= grid.cells[static_cast<size_t>(d)] +
                2.0 * kernel_halo(grid.widths(d) / model.noise_std(d), tolerance, grid.cells[static_cast<size_t>(d)]);
  const double cells = static_cast<double>(rows ? rows->size() : grid.num_cells);
  const double bytes = cells * static_cast<double>(num_inputs) * sizeof(std::int32_t) +
                       2.0 * extended * K * sizeof(double);
  return static_cast<std::int64_t>(std::min(bytes, 4.0e18));
}

namespace {

// The lattice index of Π(A x̂ + B û + a) per (cell, input), in grid rows; true where it is
// within h_d of the grid on every axis (G can be nonzero only there).
struct LatticeTargets {
  const Grid& grid;
  const std::vector<int>& halo;
  Eigen::MatrixXd drives;  // B û + a per input (rows)
  Eigen::MatrixXd moved;   // A x̂ per cell (rows)
  bool operator()(std::int64_t cell, int u, std::int64_t* t) const {
    bool near = true;
    for (int d = 0; d < grid.dim(); ++d) {
      const double nominal = moved(cell, d) + drives(u, d);
      t[d] = lattice_cell(nominal, grid.axis(d));
      near = near && t[d] >= -halo[static_cast<size_t>(d)] &&
             t[d] <= grid.cells[static_cast<size_t>(d)] - 1 + halo[static_cast<size_t>(d)];
    }
    return near;
  }
};

// The 1-D kernels G_d on ±h_d cells, the truncation bound of their tails and the slack of
// the convolution's rounding.
void build_kernels(SnappedAbstraction& s, const LinearModel& model, const Grid& grid, double tolerance) {
  const int n = grid.dim();
  std::vector<std::int64_t> terms;
  for (int d = 0; d < n; ++d) {
    const double ratio = grid.widths(d) / model.noise_std(d);
    const int h = kernel_halo(ratio, tolerance, grid.cells[static_cast<size_t>(d)]);
    s.halo.push_back(h);
    std::vector<double> k(static_cast<size_t>(2 * h + 1));
    for (int o = 0; o <= h; ++o) k[static_cast<size_t>(h + o)] = k[static_cast<size_t>(h - o)] = kernel_mass(o, ratio);
    s.kernel.push_back(std::move(k));
    // Mass beyond ±(h + ½) g, both tails (one computed mass, doubled), plus its rounding.
    s.max_truncation_bound += 2.0 * normal_upper_tail((h + 0.5) * ratio) + rounding_slack(2, 1);
    terms.push_back(2 * h + 1);
  }
  s.slack = contraction_rounding_slack(terms);

}

// The extended grid (the targets' range on every axis), the values the slab reads (axis-0
// rows within h_0 of its targets; all rows for the whole grid) and the convolution's
// workspace and strides. Returns the first axis-0 row read.
std::int64_t size_extended_grid(SnappedAbstraction& s, const Grid& grid, const LatticeTargets& lattice_target,
                                const CellRange& range, int M, bool slab, std::int64_t row_cells) {
  const int n = grid.dim();
  std::vector<std::int64_t> lo(static_cast<size_t>(n), std::numeric_limits<std::int64_t>::max()),
      hi(static_cast<size_t>(n), std::numeric_limits<std::int64_t>::min());
  std::vector<std::int64_t> t(static_cast<size_t>(n));
  for (std::int64_t cell = range.first; cell < range.end; ++cell) {
    if (!grid.inside[static_cast<size_t>(cell)]) continue;
    for (int u = 0; u < M; ++u)
      if (lattice_target(cell, u, t.data()))
        for (int d = 0; d < n; ++d) {
          lo[static_cast<size_t>(d)] = std::min(lo[static_cast<size_t>(d)], t[static_cast<size_t>(d)]);
          hi[static_cast<size_t>(d)] = std::max(hi[static_cast<size_t>(d)], t[static_cast<size_t>(d)]);
        }
  }
  double extended = 1.0;
  for (int d = 0; d < n; ++d) {
    if (lo[static_cast<size_t>(d)] > hi[static_cast<size_t>(d)]) lo[static_cast<size_t>(d)] = hi[static_cast<size_t>(d)] = 0;
    s.extended_first.push_back(static_cast<int>(lo[static_cast<size_t>(d)]));
    s.extended_cells.push_back(static_cast<int>(hi[static_cast<size_t>(d)] - lo[static_cast<size_t>(d)] + 1));
    extended *= s.extended_cells.back();
  }
  // The values the slab's G reads: axis-0 rows within h_0 of its targets, on the grid.
  std::int64_t read_begin = 0, read_end = grid.cells[0];
  if (slab) {
    read_begin = std::clamp<std::int64_t>(s.extended_first[0] - s.halo[0], 0, grid.cells[0]);
    read_end = std::clamp<std::int64_t>(s.extended_first[0] + s.extended_cells[0] + s.halo[0], read_begin,
                                        grid.cells[0]);
    s.cells[0] = static_cast<int>(read_end - read_begin);
    s.extended_first[0] -= static_cast<int>(read_begin);
  }
  s.read_first = read_begin * row_cells;
  s.read_cells = (read_end - read_begin) * row_cells;
  if (extended > static_cast<double>(std::numeric_limits<std::int32_t>::max()))
    throw Error("the snapped abstraction's extended grid has " + std::to_string(extended) +
                " cells, more than 2^31; use fewer cells");
  s.extended_num_cells = static_cast<std::int64_t>(extended);
  // Stage d of the convolution holds grid sizes below d and extended sizes from d on.
  s.workspace_cells = 0;
  for (int d = 0; d < n; ++d) {
    std::int64_t cells_here = 1;
    for (int e = 0; e < n; ++e)
      cells_here *= e < d ? s.cells[static_cast<size_t>(e)] : s.extended_cells[static_cast<size_t>(e)];
    s.workspace_cells = std::max(s.workspace_cells, cells_here);
  }
  s.extended_strides.assign(static_cast<size_t>(n), 1);
  for (int d = n - 2; d >= 0; --d)
    s.extended_strides[static_cast<size_t>(d)] =
        s.extended_strides[static_cast<size_t>(d + 1)] * s.extended_cells[static_cast<size_t>(d + 1)];
  return read_begin;
}

// target(x̂, û): the extended index of Π(A x̂ + B û + a), or −1 (beyond: value 0).
void fill_targets(SnappedAbstraction& s, const Grid& grid, const LatticeTargets& lattice_target,
                  const CellRange& range, int M, std::int64_t axis0_shift, int threads) {
  const int n = grid.dim();
  s.target.assign(static_cast<size_t>(range.size() * M), -1);
#pragma omp parallel for schedule(static) num_threads(threads) if (range.size() * M > 100000)
  for (std::int64_t row = 0; row < range.size(); ++row) {
    const std::int64_t cell = range.first + row;
    if (!grid.inside[static_cast<size_t>(cell)]) continue;
    std::int64_t here[16];
    std::vector<std::int64_t> large;
    std::int64_t* index_of = here;
    if (n > 16) {
      large.resize(static_cast<size_t>(n));
      index_of = large.data();
    }
    for (int u = 0; u < M; ++u) {
      if (!lattice_target(cell, u, index_of)) continue;
      std::int64_t index = 0;
      index_of[0] -= axis0_shift;
      for (int d = 0; d < n; ++d)
        index += (index_of[d] - s.extended_first[static_cast<size_t>(d)]) * s.extended_strides[static_cast<size_t>(d)];
      s.target[static_cast<size_t>(row * M + u)] = static_cast<std::int32_t>(index);
    }
  }
}

}  // namespace

SnappedAbstraction build_snapped_abstraction(const LinearModel& model, const Grid& grid,
                                             const Eigen::MatrixXd& inputs, double tolerance,
                                             std::int64_t memory_limit_bytes, std::optional<CellRange> rows,
                                             int threads) {
  const int n = grid.dim();
  const auto M = static_cast<int>(inputs.rows());
  const CellRange range = rows.value_or(CellRange{0, grid.num_cells});
  const std::int64_t row_cells = slab_row_cells(grid.cells);
  ensure(is_whole_rows(range, grid.cells), "a snapped slab is whole axis-0 rows of the grid");
  const std::int64_t estimate = estimate_snapped_bytes(grid, model, M, tolerance, 1, range);
  if (estimate > memory_limit_bytes)
    throw Error("the snapped abstraction needs at least " + format_bytes(estimate) + ", above the memory limit of " +
                format_bytes(memory_limit_bytes) + "; use fewer cells or inputs, or raise --memory-limit");
  SnappedAbstraction s;
  s.inputs = inputs;
  s.tolerance = tolerance;
  s.state_dim = n;
  s.num_cells = range.size();
  s.first_cell = range.first;
  s.cells = grid.cells;
  s.inside.assign(grid.inside.begin() + range.first, grid.inside.begin() + range.end);
  build_kernels(s, model, grid, tolerance);
  // Lattice index of Π(A x̂ + B û + a) per (cell, input); G is only needed there, and only
  // where it can be nonzero (within h_d of the grid): the extended grid covers that range.
  const LatticeTargets lattice_target{grid, s.halo,
                                      (inputs * model.B.transpose()).rowwise() + model.offset.transpose(),
                                      grid.centers() * model.A.transpose()};
  const std::int64_t read_begin = size_extended_grid(s, grid, lattice_target, range, M, rows.has_value(), row_cells);

  const std::int64_t axis0_shift = rows ? read_begin : 0;  // lattice_target is in grid rows
  fill_targets(s, grid, lattice_target, range, M, axis0_shift, thread_count(threads));
  return s;
}

void SnappedAbstraction::convolve(const double* values, int K, double* out, double* scratch, int requested_threads) const {
  const int threads = thread_count(requested_threads);
  const int n = state_dim;
  const double* source = values;
  // Before stage d the dimensions < d have grid sizes, those > d extended sizes.
  std::int64_t inner = K;  // K × Π_{d' > d} E_d'
  for (int d = n - 1; d >= 0; --d) {
    double* target_array = (d % 2 == 0) ? out : scratch;
    std::int64_t outer = 1;
    for (int e = 0; e < d; ++e) outer *= cells[static_cast<size_t>(e)];
    const int length = cells[static_cast<size_t>(d)], extended = extended_cells[static_cast<size_t>(d)];
    const int h = halo[static_cast<size_t>(d)], start = extended_first[static_cast<size_t>(d)];
    const double* k = kernel[static_cast<size_t>(d)].data();
    // Tiles of the inner block: the input column of one tile stays in cache for all outputs e.
    const std::int64_t tile = weighted_rows_tile_for(inner, outer);
    const std::int64_t tiles = (inner + tile - 1) / tile;
#pragma omp parallel for schedule(static) num_threads(threads) if (outer * extended * inner >= parallel_threshold)
    for (std::int64_t b = 0; b < outer * tiles; ++b) {
      const std::int64_t o = b / tiles, first = (b % tiles) * tile;
      const std::int64_t length_here = std::min(tile, inner - first);
      for (int e = 0; e < extended; ++e) {
        double* dst = target_array + (o * extended + e) * inner + first;
        // out(t) = Σ_x k(x − t + h) in(x), x ∈ [t − h, t + h] ∩ [0, length), t = lattice index of e.
        const int t = start + e;
        const int x_begin = std::max(0, t - h), x_end = std::min(length - 1, t + h);
        if (x_end < x_begin) {
          std::fill(dst, dst + length_here, 0.0);
          continue;
        }
        weighted_rows(k + (x_begin - t + h), x_end - x_begin + 1, source + (o * length + x_begin) * inner + first,
                      inner, length_here, dst);
      }
    }
    source = target_array;
    inner *= extended;
  }
}

}  // namespace mlsr
