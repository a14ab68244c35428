#include "common/abstraction/abstraction.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/core/error.hpp"
#include "common/abstraction/axis_masses.hpp"
#include "common/model/gaussian.hpp"
#include "common/core/memory.hpp"
#include "common/core/thread_count.hpp"

namespace mlsr {

std::int64_t Abstraction::nonzeros() const {
  std::int64_t total = 0;
  for (const auto& t : transitions) total += t.nonZeros();
  return total;
}

std::int64_t Abstraction::bytes() const {
  std::int64_t b = 0;
  for (const auto& t : transitions)
    b += static_cast<std::int64_t>(t.data().allocatedSize()) * static_cast<std::int64_t>(sizeof(double) + sizeof(std::int32_t)) +
         (t.outerSize() + 1) * static_cast<std::int64_t>(sizeof(std::int32_t));
  b += (outside_mass.size() + truncated_mass.size() + truncation_bound.size() + inputs.size()) *
       static_cast<std::int64_t>(sizeof(double));
  return b;
}

AbstractionSize estimate_abstraction_size(const Grid& grid, const LinearModel& model,
                                          std::int64_t num_inputs, double tolerance,
                                          std::optional<CellRange> rows) {
  const CellRange range = rows.value_or(CellRange{0, grid.num_cells});
  AbstractionSize size;
  size.cells = range.size();
  size.inside_cells = std::count(grid.inside.begin() + range.first, grid.inside.begin() + range.end, 1);
  size.inputs = num_inputs;
  // A cell that lies entirely beyond t·σ of the mean has mass < Q(t) = tolerance,
  // so at most ⌈2tσ/g⌉ + 1 cells per dimension keep a factor ≥ tolerance.
  const double t = normal_tail_quantile(tolerance);
  double per_row = 1.0;
  for (int d = 0; d < grid.dim(); ++d) {
    const double w = std::ceil(2.0 * t * model.noise_std(d) / grid.widths(d)) + 1.0;
    const auto factors = static_cast<std::int64_t>(std::min<double>(w, grid.cells[d]));
    size.max_factors.push_back(factors);
    per_row *= static_cast<double>(factors);
  }
  const double nonzeros = per_row * static_cast<double>(size.inside_cells) * static_cast<double>(num_inputs);
  const double row_arrays = static_cast<double>(size.cells) * static_cast<double>(num_inputs);
  const double bytes = nonzeros * (sizeof(double) + sizeof(std::int32_t)) +
                       row_arrays * (sizeof(std::int32_t) + 3 * sizeof(double));
  constexpr double cap = static_cast<double>(std::numeric_limits<std::int64_t>::max() / 2);
  size.nonzeros_bound = static_cast<std::int64_t>(std::min(nonzeros, cap));
  size.bytes_bound = static_cast<std::int64_t>(std::min(bytes, cap));
  return size;
}

namespace {

struct RowBuffers {
  std::vector<AxisFactors> axes;
  std::vector<int> counter;
  std::vector<std::int32_t> columns;
  std::vector<double> values;
  std::vector<std::int64_t> row_counts;
};

// Refuses (Error naming the sizes) an abstraction whose bound exceeds the memory limit or
// whose transitions for one input exceed 2^31.
void check_abstraction_fits(const AbstractionSize& size, double tolerance, std::int64_t memory_limit_bytes) {
  if (size.bytes_bound > memory_limit_bytes) {
    std::ostringstream s;
    s << "the abstraction does not fit in memory: " << size.inside_cells << " cells × " << size.inputs
      << " inputs × up to " << (size.nonzeros_bound / std::max<std::int64_t>(1, size.inside_cells * size.inputs))
      << " successors per row (";
    for (size_t d = 0; d < size.max_factors.size(); ++d) s << (d ? "·" : "") << size.max_factors[d];
    s << " per dimension at tolerance " << tolerance << ") needs up to " << format_bytes(size.bytes_bound)
      << ", above the memory limit of " << format_bytes(memory_limit_bytes)
      << "; use fewer cells or inputs, a larger abstraction.tolerance, or raise --memory-limit";
    throw Error(s.str());
  }
  if (size.nonzeros_bound / std::max<std::int64_t>(1, size.inputs) > std::numeric_limits<std::int32_t>::max())
    throw Error("the abstraction has more than 2^31 transitions for one input; use fewer cells");
}

// One inside row: the product of the axes' kept ranges for the successor mean `mean`,
// enumerated in C order (columns sorted); entries ≥ tolerance at inside cells go to buf,
// and the row's outside mass, truncated mass and truncation bound into abs at (row, u).
void enumerate_row(Abstraction& abs, RowBuffers& buf, const Grid& grid, const LinearModel& model,
                   const Eigen::VectorXd& mean, double tolerance, std::int64_t row, int u) {
  const int n = grid.dim();
  double in_box = 1.0, bound = 0.0;
  std::int64_t axis_masses = 0;  // the 1-D masses behind in_box and the dropped masses
  for (int d = 0; d < n; ++d) {
    axis_factors(mean(d), model.noise_std(d), grid.lower(d), grid.widths(d), grid.cells[d], tolerance,
                 buf.axes[static_cast<size_t>(d)]);
    in_box *= buf.axes[static_cast<size_t>(d)].in_box;
    bound += buf.axes[static_cast<size_t>(d)].dropped;
    axis_masses += static_cast<std::int64_t>(buf.axes[static_cast<size_t>(d)].mass.size()) + 1;
  }
  // Enumerate the product of the kept ranges in C order (columns sorted).
  double kept = 0.0, small = 0.0, not_inside = 0.0;
  std::int64_t count = 0, enumerated = 0;
  std::fill(buf.counter.begin(), buf.counter.end(), 0);
  while (true) {
    double value = 1.0;
    std::int64_t column = 0;
    for (int d = 0; d < n; ++d) {
      const AxisFactors& a = buf.axes[static_cast<size_t>(d)];
      const int k = buf.counter[static_cast<size_t>(d)];
      value *= a.mass[static_cast<size_t>(k)];
      column += static_cast<std::int64_t>(a.first + k) * grid.strides[static_cast<size_t>(d)];
    }
    ++enumerated;
    if (value > 0.0) {
      if (!grid.inside[static_cast<size_t>(column)]) {
        not_inside += value;
      } else if (value < tolerance) {
        small += value;
      } else {
        buf.columns.push_back(static_cast<std::int32_t>(column));
        buf.values.push_back(value);
        kept += value;
        ++count;
      }
    }
    int d = n - 1;
    while (d >= 0 && ++buf.counter[static_cast<size_t>(d)] == static_cast<int>(buf.axes[static_cast<size_t>(d)].mass.size())) {
      buf.counter[static_cast<size_t>(d)] = 0;
      --d;
    }
    if (d < 0) break;
  }
  buf.row_counts.push_back(count);
  abs.outside_mass(row, u) = (1.0 - in_box) + not_inside;
  abs.truncated_mass(row, u) = std::max(0.0, in_box - kept - not_inside);
  // Σ dropped_d from the axis masses, `small` from products of n masses.
  abs.truncation_bound(row, u) = bound + small + rounding_slack(axis_masses, 1) + rounding_slack(enumerated, n);
}

// The CSR matrix of one input from the first `team` threads' blocks, in row order (so
// independent of the thread count).
void assemble_rows(TransitionMatrix& P, const std::vector<RowBuffers>& buffers, int team, std::int64_t N,
                   std::int64_t columns) {
  const auto used = buffers.begin() + team;
  std::int64_t nonzeros = 0;
  for (auto b = buffers.begin(); b != used; ++b) nonzeros += static_cast<std::int64_t>(b->values.size());
  P.resize(N, columns);
  P.resizeNonZeros(nonzeros);
  std::int32_t* outer = P.outerIndexPtr();
  std::int32_t* inner = P.innerIndexPtr();
  double* values = P.valuePtr();
  std::int64_t row = 0, offset = 0;
  outer[0] = 0;
  for (auto it = buffers.begin(); it != used; ++it) {
    const RowBuffers& b = *it;
    std::copy(b.columns.begin(), b.columns.end(), inner + offset);
    std::copy(b.values.begin(), b.values.end(), values + offset);
    for (std::int64_t c : b.row_counts) {
      offset += c;
      outer[++row] = static_cast<std::int32_t>(offset);
    }
  }
  ensure(row == N && offset == nonzeros, "abstraction assembly lost rows");
}

// A slab reads W on the cells its rows reach: columns relative to the first of them.
void make_columns_relative(Abstraction& abs, std::int64_t first) {
  std::int32_t lowest = std::numeric_limits<std::int32_t>::max(), highest = -1;
  for (const TransitionMatrix& P : abs.transitions)
    for (std::int64_t e = 0; e < P.nonZeros(); ++e) {
      lowest = std::min(lowest, P.innerIndexPtr()[e]);
      highest = std::max(highest, P.innerIndexPtr()[e]);
    }
  if (highest < 0) lowest = highest = static_cast<std::int32_t>(first);
  abs.column_offset = lowest;
  abs.read_cells = highest < lowest ? 0 : highest - lowest + 1;
  for (TransitionMatrix& P : abs.transitions)
    for (std::int64_t e = 0; e < P.nonZeros(); ++e) P.innerIndexPtr()[e] -= lowest;
}

}  // namespace

Abstraction build_abstraction(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                              double tolerance, std::int64_t memory_limit_bytes, std::optional<CellRange> rows,
                              int threads) {
  const CellRange range = rows.value_or(CellRange{0, grid.num_cells});
  ensure(range.first >= 0 && range.first <= range.end && range.end <= grid.num_cells, "abstraction rows within the grid");
  const AbstractionSize size = estimate_abstraction_size(grid, model, inputs.rows(), tolerance, range);
  check_abstraction_fits(size, tolerance, memory_limit_bytes);

  const int n = grid.dim();
  const std::int64_t N = range.size(), first = range.first;
  const auto M = static_cast<int>(inputs.rows());
  Abstraction abs;
  abs.first_cell = first;
  abs.read_cells = grid.num_cells;
  abs.inputs = inputs;
  abs.tolerance = tolerance;
  abs.state_dim = n;
  abs.transitions.resize(static_cast<size_t>(M));
  abs.outside_mass = Eigen::MatrixXd::Zero(N, M);
  abs.truncated_mass = Eigen::MatrixXd::Zero(N, M);
  abs.truncation_bound = Eigen::MatrixXd::Zero(N, M);

  // One contiguous block of rows per thread of the team the runtime actually
  // grants (it may be smaller than asked: thread limits, nested regions).
  const int max_threads = thread_count(threads);
  std::vector<RowBuffers> buffers(static_cast<size_t>(max_threads));
  int team = 1;

  const Eigen::MatrixXd centers = grid.centers();
  for (int u = 0; u < M; ++u) {
    const Eigen::VectorXd drive = model.B * inputs.row(u).transpose() + model.offset;
#pragma omp parallel num_threads(max_threads)
    {
      const int t = omp_get_thread_num();
#pragma omp single
      team = omp_get_num_threads();  // the implicit barrier publishes it
      const std::int64_t first_row = N * t / team, end_row = N * (t + 1) / team;
      RowBuffers& buf = buffers[static_cast<size_t>(t)];
      buf.axes.resize(static_cast<size_t>(n));
      buf.counter.assign(static_cast<size_t>(n), 0);
      buf.columns.clear();
      buf.values.clear();
      buf.row_counts.clear();
      Eigen::VectorXd mean(n);
      for (std::int64_t row = first_row; row < end_row; ++row) {
        const std::int64_t cell = first + row;
        if (!grid.inside[static_cast<size_t>(cell)]) {
          buf.row_counts.push_back(0);
          abs.outside_mass(row, u) = 1.0;
          continue;
        }
        mean.noalias() = model.A * centers.row(cell).transpose();
        mean += drive;
        enumerate_row(abs, buf, grid, model, mean, tolerance, row, u);
      }
    }
    // Assemble the CSR matrix block by block, in row order (thread-count independent).
    assemble_rows(abs.transitions[static_cast<size_t>(u)], buffers, team, N, grid.num_cells);
  }
  if (rows) make_columns_relative(abs, first);
  return abs;
}

}  // namespace mlsr
