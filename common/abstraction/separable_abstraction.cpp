#include "common/abstraction/separable_abstraction.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/axis_masses.hpp"
#include "common/core/error.hpp"
#include "common/model/gaussian.hpp"
#include "common/core/memory.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/core/thread_count.hpp"

namespace mlsr {

bool is_separable(const LinearModel& model) {
  const Eigen::MatrixXd& A = model.A;
  for (Eigen::Index r = 0; r < A.rows(); ++r)
    for (Eigen::Index c = 0; c < A.cols(); ++c)
      if (r != c && A(r, c) != 0.0) return false;
  return true;
}

std::int64_t SeparableStageCache::bytes() const {
  std::int64_t b = static_cast<std::int64_t>(values.size() * sizeof(double));
  for (const auto& p : partial) b += static_cast<std::int64_t>(p.size() * sizeof(double));
  return b;
}

std::int64_t SeparableAbstraction::bytes() const {
  return static_cast<std::int64_t>(masses.size() * sizeof(double) +
                                   first.size() * (2 * sizeof(std::int32_t) + sizeof(std::int64_t)) + inside.size() +
                                   block_weights.size() * sizeof(double) +
                                   block_first.size() * (sizeof(std::int32_t) + sizeof(std::int64_t)));
}

double separable_axis_tolerance(const Grid& grid, const LinearModel& model, double tolerance, int d) {
  if (tolerance <= 0.0) return tolerance;
  // peak_e, the mass of a cell centred on the mean (rounded up), bounds every 1-D mass on axis e.
  double others = 1.0;
  for (int e = 0; e < grid.dim(); ++e) {
    if (e == d) continue;
    const double h = 0.5 * grid.widths(e) / model.noise_std(e);
    others *= std::min(1.0, normal_interval_mass(-h, h) * (1.0 + 1e-12));
  }
  return tolerance / others;
}

double separable_factor_threshold(const Grid& grid, const LinearModel& model, double tolerance, int d,
                                  const SeparableOptions& options) {
  return options.scaled_axis_tolerance ? separable_axis_tolerance(grid, model, tolerance, d) : tolerance;
}

int separable_stage_groups(const LinearModel& model, const Eigen::MatrixXd& inputs) {
  const auto n = static_cast<int>(model.A.rows());
  std::vector<Eigen::VectorXd> seen;
  for (Eigen::Index u = 0; u < inputs.rows(); ++u) {
    const Eigen::VectorXd drive = model.B * inputs.row(u).transpose() + model.offset;
    const Eigen::VectorXd tail = drive.tail(n - 1);
    bool found = false;
    for (const auto& t : seen) found = found || (t.array() == tail.array()).all();
    if (!found) seen.push_back(tail);
  }
  return static_cast<int>(seen.size());
}

double estimate_separable_work(const Grid& grid, const LinearModel& model, std::int64_t num_inputs, int stage_groups,
                               double tolerance, int value_vectors, const SeparableOptions& options) {
  double work = 0.0;
  for (int d = 0; d < grid.dim(); ++d) {
    const double t = normal_tail_quantile(std::max(separable_factor_threshold(grid, model, tolerance, d, options), 1e-300));
    const double w = std::min<double>(std::ceil(2.0 * t * model.noise_std(d) / grid.widths(d)) + 1.0, grid.cells[d]);
    // Stage 0 runs for every input, stages d ≥ 1 once per stage group (every input in 1-D).
    const double runs = d == 0 || grid.dim() == 1 ? static_cast<double>(num_inputs) : static_cast<double>(stage_groups);
    work += runs * w;
  }
  return work * static_cast<double>(grid.num_cells) * std::max(1, value_vectors);
}

std::int64_t estimate_separable_bytes(const Grid& grid, const LinearModel& model, std::int64_t num_inputs,
                                      double tolerance) {
  const double t = normal_tail_quantile(std::max(tolerance, 1e-300));
  double entries = 0.0, rows = 0.0;
  for (int d = 0; d < grid.dim(); ++d) {
    const double w = std::min<double>(std::ceil(2.0 * t * model.noise_std(d) / grid.widths(d)) + 1.0, grid.cells[d]);
    entries += w * grid.cells[d];
    rows += grid.cells[d];
  }
  // The factor rows, and the same in blocks of band_block_rows (windows ≤ w + block − 1).
  const double B = SeparableAbstraction::band_block_rows;
  const double bytes = static_cast<double>(num_inputs) * (entries * sizeof(double) + rows * 16.0) +
                       static_cast<double>(num_inputs) * ((entries + rows * B) * sizeof(double) + rows * 16.0) +
                       static_cast<double>(grid.num_cells);
  return static_cast<std::int64_t>(std::min(bytes, 4.0e18));
}

namespace {

// Refuses a model whose A is not diagonal in the grid frame and a size above the memory limit.
void check_separable_applies(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                             double tolerance, std::int64_t memory_limit_bytes) {
  if (!is_separable(model)) {
    double largest = 0.0;
    for (Eigen::Index r = 0; r < model.A.rows(); ++r)
      for (Eigen::Index c = 0; c < model.A.cols(); ++c)
        if (r != c) largest = std::max(largest, std::abs(model.A(r, c)));
    std::ostringstream s;
    s << "abstraction.method = \"separable\" needs A diagonal in the grid frame, but its largest off-diagonal "
      << "entry is " << largest << "; use \"exact\", \"snapped\" or \"auto\"";
    throw Error(s.str());
  }
  const std::int64_t estimate = estimate_separable_bytes(grid, model, inputs.rows(), tolerance);
  if (estimate > memory_limit_bytes)
    throw Error("the separable abstraction needs up to " + format_bytes(estimate) + ", above the memory limit of " +
                format_bytes(memory_limit_bytes) + "; use fewer cells or inputs, or raise --memory-limit");
}

// The 1-D factors per (u, d, k): kept range, masses, in-box mass and dropped mass (in_box,
// dropped per factor row); rows of inputs with bitwise the same drive(d) are shared.
void build_factor_rows(SeparableAbstraction& s, const LinearModel& model, const Grid& grid,
                       const Eigen::MatrixXd& inputs, std::vector<double>& in_box, std::vector<double>& dropped,
                       std::vector<int>& max_count) {
  const int n = grid.dim();
  const auto M = static_cast<int>(inputs.rows());
  // Per (u, d, k): kept range, in-box mass and dropped mass of the 1-D factor. The rows of
  // (u, d) depend on u only through drive(d): inputs with the same drive bitwise share them.
  AxisFactors axis;
  std::vector<double> drives;  // (u, d) → drive(d), for the sharing
  for (int u = 0; u < M; ++u) {
    const Eigen::VectorXd drive = model.B * inputs.row(u).transpose() + model.offset;
    for (int d = 0; d < n; ++d) {
      drives.push_back(drive(d));
      std::int64_t shared = -1;
      for (int v = 0; v < u && shared < 0; ++v)
        if (drives[static_cast<size_t>(v * n + d)] == drive(d)) shared = s.row_base[static_cast<size_t>(v * n + d)];
      if (shared >= 0) {
        s.row_base.push_back(shared);
        continue;
      }
      s.row_base.push_back(static_cast<std::int64_t>(s.first.size()));
      for (int k = 0; k < grid.cells[static_cast<size_t>(d)]; ++k) {
        const double centre = grid.lower(d) + (static_cast<double>(k) + 0.5) * grid.widths(d);
        const double mean = model.A(d, d) * centre + drive(d);
        axis_factors(mean, model.noise_std(d), grid.lower(d), grid.widths(d), grid.cells[static_cast<size_t>(d)],
                     s.axis_tolerance[static_cast<size_t>(d)], axis);
        s.first.push_back(axis.first);
        s.count.push_back(static_cast<std::int32_t>(axis.mass.size()));
        s.offset.push_back(static_cast<std::int64_t>(s.masses.size()));
        s.masses.insert(s.masses.end(), axis.mass.begin(), axis.mass.end());
        in_box.push_back(axis.in_box);
        dropped.push_back(axis.dropped);
        max_count[static_cast<size_t>(d)] = std::max(max_count[static_cast<size_t>(d)], static_cast<int>(axis.mass.size()));
      }
    }
  }
}

// The band blocks of band_block_rows outputs, once per distinct row set.
void build_band_blocks(SeparableAbstraction& s, const Grid& grid, int M) {
  const int n = grid.dim();
  constexpr int R = SeparableAbstraction::band_block_rows;
  for (int u = 0; u < M; ++u)
    for (int d = 0; d < n; ++d) {
      const std::int64_t rb = s.row_base[static_cast<size_t>(u * n + d)];
      std::int64_t shared = -1;
      for (int v = 0; v < u * n + d && shared < 0; ++v)
        if (s.row_base[static_cast<size_t>(v)] == rb && v % n == d) shared = s.block_base[static_cast<size_t>(v)];
      if (shared >= 0) {
        s.block_base.push_back(shared);
        continue;
      }
      s.block_base.push_back(static_cast<std::int64_t>(s.block_first.size()));
      const int length = grid.cells[static_cast<size_t>(d)];
      for (int k0 = 0; k0 < length; k0 += R) {
        std::int32_t lo = std::numeric_limits<std::int32_t>::max(), hi = 0;
        for (int k = k0; k < std::min(k0 + R, length); ++k) {
          const auto r = static_cast<size_t>(rb + k);
          lo = std::min(lo, s.first[r]);
          hi = std::max(hi, s.first[r] + s.count[r]);
        }
        hi = std::max(hi, lo);
        s.block_first.push_back(lo);
        s.block_offset.push_back(static_cast<std::int64_t>(s.block_weights.size()));
        const size_t at = s.block_weights.size();
        s.block_weights.resize(at + static_cast<size_t>(hi - lo) * R, 0.0);
        for (int k = k0; k < std::min(k0 + R, length); ++k) {
          const auto r = static_cast<size_t>(rb + k);
          for (std::int32_t t = 0; t < s.count[r]; ++t)
            s.block_weights[at + static_cast<size_t>(s.first[r] + t - lo) * R + static_cast<size_t>(k - k0)] =
                s.masses[static_cast<size_t>(s.offset[r] + t)];
        }
      }
    }
}

// Stage groups: the inputs with the same rows on every axis ≥ 1 share their stages.
void build_stage_groups(SeparableAbstraction& s, const SeparableOptions& options, int n, int M) {
  s.share_stages = options.share_stages && n > 1;
  s.stage_group.assign(static_cast<size_t>(M), -1);
  for (int u = 0; u < M; ++u) {
    for (int v = 0; v < u && s.stage_group[static_cast<size_t>(u)] < 0; ++v) {
      bool same = true;
      for (int d = 1; d < n; ++d)
        same = same && s.row_base[static_cast<size_t>(u * n + d)] == s.row_base[static_cast<size_t>(v * n + d)];
      if (same) s.stage_group[static_cast<size_t>(u)] = s.stage_group[static_cast<size_t>(v)];
    }
    if (s.stage_group[static_cast<size_t>(u)] < 0) s.stage_group[static_cast<size_t>(u)] = s.num_stage_groups++;
  }
}

// The axis-0 rows the slab's factors reach (all rows for the whole grid).
void find_read_rows(SeparableAbstraction& s, const Grid& grid, int M, bool slab) {
  const int n = grid.dim();
  s.read_first_row = 0;
  s.read_rows = grid.cells[0];
  if (slab) {
    std::int64_t lo = s.first_row, hi = s.first_row;
    bool any = false;
    for (int u = 0; u < M; ++u)
      for (std::int64_t k = s.first_row; k < s.first_row + s.slab_rows; ++k) {
        const auto r = static_cast<size_t>(s.row_base[static_cast<size_t>(u * n)] + k);
        if (s.count[r] == 0) continue;
        lo = any ? std::min<std::int64_t>(lo, s.first[r]) : s.first[r];
        hi = any ? std::max<std::int64_t>(hi, s.first[r] + s.count[r]) : s.first[r] + s.count[r];
        any = true;
      }
    s.read_first_row = lo;
    s.read_rows = hi - lo;
  }
}

// Truncation per row (cell, u): in_box − kept = Π in_box_d − Π kept_d ≤ Σ_d dropped_d; the
// maxima over the slab's rows.
void record_truncation(SeparableAbstraction& s, const Grid& grid, const CellRange& range, int M,
                       const std::vector<double>& in_box, const std::vector<double>& dropped, int threads) {
  const int n = grid.dim();
  double worst_mass = 0.0, worst_bound = 0.0;
#pragma omp parallel for reduction(max : worst_mass, worst_bound) schedule(static) num_threads(threads) if (range.size() * M > 100000)
  for (std::int64_t row = 0; row < range.size() * M; ++row) {
    const std::int64_t cell = range.first + row / M;
    const int u = static_cast<int>(row % M);
    if (!grid.inside[static_cast<size_t>(cell)]) continue;
    double box = 1.0, kept = 1.0, bound = 0.0;
    std::int64_t axis_masses = 0;  // behind in_box_d and dropped_d
    for (int d = 0; d < n; ++d) {
      const std::int64_t k = (cell / grid.strides[static_cast<size_t>(d)]) % grid.cells[static_cast<size_t>(d)];
      const auto r = static_cast<size_t>(s.row_base[static_cast<size_t>(u * n + d)] + k);
      box *= in_box[r];
      kept *= in_box[r] - dropped[r];
      bound += dropped[r];
      axis_masses += s.count[r] + 1;
    }
    worst_mass = std::max(worst_mass, std::max(0.0, box - kept));
    worst_bound = std::max(worst_bound, bound + rounding_slack(axis_masses, 1));
  }
  s.max_truncated_mass = worst_mass;
  s.max_truncation_bound = worst_bound;
}

}  // namespace

SeparableAbstraction build_separable_abstraction(const LinearModel& model, const Grid& grid,
                                                 const Eigen::MatrixXd& inputs, double tolerance,
                                                 std::int64_t memory_limit_bytes, std::optional<CellRange> rows,
                                                 SeparableOptions options, int threads) {
  check_separable_applies(model, grid, inputs, tolerance, memory_limit_bytes);

  const int n = grid.dim();
  const auto M = static_cast<int>(inputs.rows());
  const CellRange range = rows.value_or(CellRange{0, grid.num_cells});
  const std::int64_t row_cells = slab_row_cells(grid.cells);
  ensure(is_whole_rows(range, grid.cells), "a separable slab is whole axis-0 rows of the grid");
  SeparableAbstraction s;
  s.inputs = inputs;
  s.tolerance = tolerance;
  s.state_dim = n;
  s.num_cells = range.size();
  s.cells = grid.cells;
  s.strides = grid.strides;
  s.inside.assign(grid.inside.begin() + range.first, grid.inside.begin() + range.end);
  s.all_inside = std::all_of(s.inside.begin(), s.inside.end(), [](std::uint8_t b) { return b != 0; });
  s.first_row = range.first / row_cells;
  s.slab_rows = range.size() / row_cells;

  s.axis_tolerance.resize(static_cast<size_t>(n));
  for (int d = 0; d < n; ++d)
    s.axis_tolerance[static_cast<size_t>(d)] = separable_factor_threshold(grid, model, tolerance, d, options);

  // Per (u, d, k): kept range, in-box mass and dropped mass of the 1-D factor.
  std::vector<double> in_box, dropped;
  std::vector<int> max_count(static_cast<size_t>(n), 0);
  build_factor_rows(s, model, grid, inputs, in_box, dropped, max_count);
  build_band_blocks(s, grid, M);
  build_stage_groups(s, options, n, M);
  s.slack = contraction_rounding_slack(std::vector<std::int64_t>(max_count.begin(), max_count.end()));
  find_read_rows(s, grid, M, rows.has_value());
  s.workspace_cells = std::max(s.num_cells, s.read_rows * row_cells);

  record_truncation(s, grid, range, M, in_box, dropped, thread_count(threads));
  return s;
}

namespace {

constexpr int kBlockRows = SeparableAbstraction::band_block_rows;
constexpr int kVectors = 3;  // column vectors per block: 4 × 3 accumulators

using Lanes4 = double __attribute__((vector_size(32)));

// kBlockRows outputs × kVectors columns (Vec: 4 lanes, or one), each entry the chain
// acc ← acc + w_j·x_j over the window rows j in ascending order. Outputs [r_lo, r_hi) are
// stored: output r of column v at dst[v] + r·out_stride. Always inlined, so that each
// instruction-set clone of band_stage compiles it for its own target.
template <class Vec>
__attribute__((always_inline)) inline void band_block(const double* w, std::int64_t window, const double* const* src, std::int64_t row_stride,
                       double* const* dst, std::int64_t out_stride, int r_lo, int r_hi) {
  Vec acc[kBlockRows][kVectors] = {};
  for (std::int64_t j = 0; j < window; ++j) {
    Vec x[kVectors];
    for (int v = 0; v < kVectors; ++v) std::memcpy(&x[v], src[v] + j * row_stride, sizeof(Vec));
    const double* wj = w + j * kBlockRows;
    for (int r = 0; r < kBlockRows; ++r)
      for (int v = 0; v < kVectors; ++v) acc[r][v] += wj[r] * x[v];
  }
  for (int r = r_lo; r < r_hi; ++r)
    for (int v = 0; v < kVectors; ++v) std::memcpy(dst[v] + r * out_stride, &acc[r][v], sizeof(Vec));
}

// Out of line and compiled per instruction set (as weighted_rows): FMA where the CPU has it.
// Columns are (line o, entry i): `columns` of them, each `lanes` wide, column c at
// line c / per_line, entry (c % per_line)·lanes + lane_first.
struct StageShape {
  std::int64_t inner, length, outputs, output_first, source_first, lines;
};

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void band_stage(const SeparableAbstraction& s, std::int64_t row_base, std::int64_t block_base, const StageShape& g,
                const double* source, double* target, bool parallel, int threads) {
  const std::int64_t per_line4 = g.inner / 4, scalar_first = per_line4 * 4, per_line1 = g.inner - scalar_first;
  const std::int64_t vector_columns = g.lines * per_line4, scalar_columns = g.lines * per_line1;
  const std::int64_t vector_groups = (vector_columns + kVectors - 1) / kVectors;
  const std::int64_t groups = vector_groups + (scalar_columns + kVectors - 1) / kVectors;
  const std::int64_t block_lo = g.output_first / kBlockRows;
  const std::int64_t block_hi = (g.output_first + g.outputs + kBlockRows - 1) / kBlockRows;
#pragma omp parallel for schedule(static) num_threads(threads) if (parallel)
  for (std::int64_t group = 0; group < groups; ++group) {
    const bool vec = group < vector_groups;
    const std::int64_t c0 = vec ? group * kVectors : (group - vector_groups) * kVectors;
    const std::int64_t columns = vec ? vector_columns : scalar_columns;
    // Column v's line and entry (a partial group repeats its last column: same value, same place).
    std::int64_t line[kVectors], entry[kVectors];
    for (int v = 0; v < kVectors; ++v) {
      const std::int64_t c = std::min(c0 + v, columns - 1);
      line[v] = vec ? c / per_line4 : c / per_line1;
      entry[v] = vec ? (c % per_line4) * 4 : scalar_first + c % per_line1;
    }
    for (std::int64_t b = block_lo; b < block_hi; ++b) {
      const std::int64_t k0 = b * kBlockRows;
      const int r_lo = static_cast<int>(std::max<std::int64_t>(0, g.output_first - k0));
      const int r_hi = static_cast<int>(std::min<std::int64_t>({kBlockRows, g.output_first + g.outputs - k0, g.length - k0}));
      // The window of the stored outputs only (a slab's read rows cover those).
      std::int64_t lo = std::numeric_limits<std::int64_t>::max(), hi = 0;
      for (int r = r_lo; r < r_hi; ++r) {
        const auto row = static_cast<size_t>(row_base + k0 + r);
        lo = std::min<std::int64_t>(lo, s.first[row]);
        hi = std::max<std::int64_t>(hi, s.first[row] + s.count[row]);
      }
      const auto blk = static_cast<size_t>(block_base + b);
      const double* w = s.block_weights.data() + s.block_offset[blk] + (lo - s.block_first[blk]) * kBlockRows;
      const double* src[kVectors];
      double* dst[kVectors];
      for (int v = 0; v < kVectors; ++v) {
        src[v] = source + (line[v] * g.length + (lo - g.source_first)) * g.inner + entry[v];
        dst[v] = target + (line[v] * g.outputs + (k0 - g.output_first)) * g.inner + entry[v];
      }
      const std::int64_t window = std::max<std::int64_t>(0, hi - lo);
      if (vec)
        band_block<Lanes4>(w, window, src, g.inner, dst, g.inner, r_lo, r_hi);
      else
        band_block<double>(w, window, src, g.inner, dst, g.inner, r_lo, r_hi);
    }
  }
}

}  // namespace

void SeparableAbstraction::contract(int d, int input, const double* source, int K, double* target, int threads) const {
  const int n = state_dim;
  std::int64_t grid_cells = 1;
  for (int c : cells) grid_cells *= c;
  const std::int64_t row_cells = grid_cells / cells[0];
  StageShape g;
  g.inner = strides[static_cast<size_t>(d)] * K;  // contiguous block per axis index
  g.length = cells[static_cast<size_t>(d)];
  const std::int64_t per_row = g.length * strides[static_cast<size_t>(d)];
  // Stages d > 0 run over the read rows; the last one (axis 0) writes the slab's rows,
  // reading the read rows (an axis-0 index x is row x − read_first_row of `source`).
  g.lines = d > 0 ? read_rows * row_cells / per_row : 1;
  g.outputs = d > 0 ? g.length : slab_rows;
  g.output_first = d > 0 ? 0 : first_row;
  g.source_first = d > 0 ? 0 : read_first_row;
  band_stage(*this, row_base[static_cast<size_t>(input * n + d)], block_base[static_cast<size_t>(input * n + d)], g,
             source, target, num_cells * K >= parallel_threshold, threads);
}

void SeparableAbstraction::expectation(int input, const double* values, int K, double* out, double* scratch,
                                       int requested_threads) const {
  const int threads = thread_count(requested_threads);
  const int n = state_dim;
  const std::int64_t N = num_cells;
  if (!share_stages) {
    const double* source = values;
    for (int d = n - 1; d >= 0; --d) {  // contract the last dimension first
      // The last stage (d = 0) writes to out; earlier stages alternate so that it does.
      double* target = (d % 2 == 0) ? out : scratch;
      contract(d, input, source, K, target, threads);
      source = target;
    }
  } else {
    const std::int64_t read_entries = read_rows * (strides[0] * K);
    const auto g = static_cast<size_t>(stage_group[static_cast<size_t>(input)]);
    std::lock_guard<std::mutex> lock(cache_.mutex);
    // A different value array (by content) or K: every group's result is stale.
    const bool same_values = cache_.K == K && cache_.values.size() == static_cast<size_t>(read_entries) &&
                             std::memcmp(cache_.values.data(), values, static_cast<size_t>(read_entries) * sizeof(double)) == 0;
    if (!same_values) {
      if (cache_.K != K) {
        cache_.partial.assign(static_cast<size_t>(num_stage_groups), {});
        cache_.values.assign(static_cast<size_t>(read_entries), 0.0);
        cache_.K = K;
      }
      std::copy(values, values + read_entries, cache_.values.begin());
      cache_.valid.assign(static_cast<size_t>(num_stage_groups), 0);
    }
    std::vector<double>& partial = cache_.partial[g];
    if (!cache_.valid[g]) {
      if (partial.size() != static_cast<size_t>(read_entries)) partial.assign(static_cast<size_t>(read_entries), 0.0);
      // Stages n−1 … 2 alternate between out and scratch; stage 1 writes the group's result.
      const double* source = values;
      for (int d = n - 1; d >= 1; --d) {
        double* target = d == 1 ? partial.data() : (d % 2 == 0 ? scratch : out);
        contract(d, input, source, K, target, threads);
        source = target;
      }
      cache_.valid[g] = 1;
    }
    contract(0, input, partial.data(), K, out, threads);
  }
  if (!all_inside)
    for (std::int64_t cell = 0; cell < N; ++cell)
      if (!inside[static_cast<size_t>(cell)]) std::fill(out + cell * K, out + (cell + 1) * K, 0.0);
}

double SeparableAbstraction::input_multiply_adds(int u, int K, bool later_stages) const {
  const int n = state_dim;
  std::int64_t grid_cells = 1;
  for (int c : cells) grid_cells *= c;
  const std::int64_t row_cells = grid_cells / cells[0];
  auto stage = [&](int d) {
    // Stage d > 0 runs over the read rows, stage 0 writes the slab's rows.
    const std::int64_t first_k = d > 0 ? 0 : first_row, end_k = d > 0 ? cells[static_cast<size_t>(d)] : first_row + slab_rows;
    const std::int64_t lines = d > 0 ? read_rows * row_cells / cells[static_cast<size_t>(d)] : row_cells;
    double terms = 0.0;
    for (std::int64_t k = first_k; k < end_k; ++k)
      terms += count[static_cast<size_t>(row_base[static_cast<size_t>(u * n + d)] + k)];
    return terms * static_cast<double>(lines) * K;
  };
  double total = stage(0);
  for (int d = 1; d < n && later_stages; ++d) total += stage(d);
  return total;
}

double SeparableAbstraction::sweep_multiply_adds(int K) const {
  double total = 0.0;
  std::vector<std::uint8_t> counted(static_cast<size_t>(num_stage_groups), 0);
  for (int u = 0; u < num_inputs(); ++u) {
    const auto g = static_cast<size_t>(stage_group[static_cast<size_t>(u)]);
    total += input_multiply_adds(u, K, !share_stages || !counted[g]);
    counted[g] = 1;
  }
  return total;
}

}  // namespace mlsr
