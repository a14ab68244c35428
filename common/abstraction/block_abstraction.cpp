#include "common/abstraction/block_abstraction.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <numeric>
#include <sstream>

#include "common/abstraction/block_stage.hpp"
#include "common/core/error.hpp"
#include "common/model/gaussian.hpp"
#include "common/core/memory.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/core/thread_count.hpp"

namespace mlsr {

std::vector<std::vector<int>> find_blocks(const Eigen::MatrixXd& A, const Eigen::MatrixXd& covariance) {
  const auto n = static_cast<int>(A.rows());
  ensure(A.cols() == n && covariance.rows() == n && covariance.cols() == n, "find_blocks: n × n matrices");
  std::vector<int> parent(static_cast<size_t>(n));
  std::iota(parent.begin(), parent.end(), 0);
  auto root = [&](int i) {
    while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
    return i;
  };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (i != j && (A(i, j) != 0.0 || covariance(i, j) != 0.0)) parent[static_cast<size_t>(root(i))] = root(j);
  std::vector<std::vector<int>> blocks;
  std::vector<int> block_of_root(static_cast<size_t>(n), -1);
  for (int i = 0; i < n; ++i) {  // ascending i: blocks ordered by their first coordinate
    int& b = block_of_root[static_cast<size_t>(root(i))];
    if (b < 0) {
      b = static_cast<int>(blocks.size());
      blocks.emplace_back();
    }
    blocks[static_cast<size_t>(b)].push_back(i);
  }
  return blocks;
}

std::vector<std::vector<int>> model_blocks(const LinearModel& model) {
  const Eigen::VectorXd variance = model.noise_std.array().square();
  return find_blocks(model.A, Eigen::MatrixXd(variance.asDiagonal()));
}

std::string blocks_text(const std::vector<std::vector<int>>& blocks) {
  std::ostringstream s;
  for (size_t b = 0; b < blocks.size(); ++b) {
    s << (b ? " {" : "{");
    for (size_t k = 0; k < blocks[b].size(); ++k) s << (k ? ", x" : "x") << blocks[b][k] + 1;
    s << "}";
  }
  return s.str();
}

namespace {

// The sub-grid and model of one block, with the block's distinct drives as its inputs:
// B = I and offset 0, so that the mean A_bb z_b + drive is the exact mode's formula.
struct BlockSetup {
  Grid grid;
  LinearModel model;
  Eigen::MatrixXd drives;            // distinct drives × |b|
  std::vector<std::int32_t> drive_of;  // per input
};

BlockSetup block_setup(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs, const std::vector<int>& dims) {
  const auto k = static_cast<int>(dims.size());
  BlockSetup s;
  s.grid.lower.resize(k);
  s.grid.upper.resize(k);
  s.grid.widths.resize(k);
  s.model.A.resize(k, k);
  s.model.noise_std.resize(k);
  for (int i = 0; i < k; ++i) {
    const int d = dims[static_cast<size_t>(i)];
    s.grid.lower(i) = grid.lower(d);
    s.grid.upper(i) = grid.upper(d);
    s.grid.widths(i) = grid.widths(d);
    s.grid.cells.push_back(grid.cells[static_cast<size_t>(d)]);
    s.model.noise_std(i) = model.noise_std(d);
    for (int j = 0; j < k; ++j) s.model.A(i, j) = model.A(d, dims[static_cast<size_t>(j)]);
  }
  s.grid.strides.assign(static_cast<size_t>(k), 1);
  for (int i = k - 2; i >= 0; --i)
    s.grid.strides[static_cast<size_t>(i)] = s.grid.strides[static_cast<size_t>(i + 1)] * s.grid.cells[static_cast<size_t>(i + 1)];
  s.grid.num_cells = s.grid.strides[0] * s.grid.cells[0];
  s.grid.inside.assign(static_cast<size_t>(s.grid.num_cells), 1);  // X is the full grid's matter (values 0 there)
  s.model.B = Eigen::MatrixXd::Identity(k, k);
  s.model.offset = Eigen::VectorXd::Zero(k);
  s.model.C = Eigen::MatrixXd::Identity(k, k);
  s.model.Bw = Eigen::MatrixXd(s.model.noise_std.asDiagonal());
  s.model.frame = Eigen::MatrixXd::Identity(k, k);
  std::vector<Eigen::VectorXd> seen;
  for (Eigen::Index u = 0; u < inputs.rows(); ++u) {
    const Eigen::VectorXd drive = model.B * inputs.row(u).transpose() + model.offset;  // as the exact mode
    Eigen::VectorXd mine(k);
    for (int i = 0; i < k; ++i) mine(i) = drive(dims[static_cast<size_t>(i)]);
    std::int32_t found = -1;
    for (size_t g = 0; g < seen.size() && found < 0; ++g)
      if ((seen[g].array() == mine.array()).all()) found = static_cast<std::int32_t>(g);
    if (found < 0) {
      found = static_cast<std::int32_t>(seen.size());
      seen.push_back(mine);
    }
    s.drive_of.push_back(found);
  }
  s.drives.resize(static_cast<Eigen::Index>(seen.size()), k);
  for (size_t g = 0; g < seen.size(); ++g) s.drives.row(static_cast<Eigen::Index>(g)) = seen[g].transpose();
  return s;
}

// stage_key[b][u]: the distinct tuples (drive_b, …, drive_{B−1}) of the inputs.
std::vector<std::vector<std::int32_t>> stage_keys(const std::vector<std::vector<std::int32_t>>& drive_of) {
  const auto B = drive_of.size();
  std::vector<std::vector<std::int32_t>> key(B);
  for (size_t c = B; c-- > 0;) {
    std::map<std::pair<std::int32_t, std::int32_t>, std::int32_t> ids;
    for (size_t u = 0; u < drive_of[c].size(); ++u) {
      const std::pair<std::int32_t, std::int32_t> tuple{drive_of[c][u], c + 1 < B ? key[c + 1][u] : 0};
      const auto it = ids.emplace(tuple, static_cast<std::int32_t>(ids.size())).first;
      key[c].push_back(it->second);
    }
  }
  return key;
}

// At most this many entries in any row of a block: the offsets o (successor cell − the
// mean's cell, per coordinate) whose bound Π_d m_d(o_d) is ≥ tolerance, with m_d(0) the
// mass of a cell centred on the mean (≥ every 1-D mass) and m_d(o) the mass of the cell
// interval [(|o| − 1)·g, |o|·g] from the mean (the nearest the cell can be); a kept entry
// is a product of masses ≤ these, ≥ tolerance. Π_d w_d when that box is too large to count.
double block_row_bound(const BlockSetup& s, double tolerance, const AbstractionSize& size) {
  const int k = s.grid.dim();
  double box = 1.0;
  for (std::int64_t w : size.max_factors) box *= static_cast<double>(w);
  if (tolerance <= 0.0 || box > 2e6) return box;
  std::vector<std::vector<double>> bound(static_cast<size_t>(k));
  for (int d = 0; d < k; ++d) {
    const double r = s.grid.widths(d) / s.model.noise_std(d);
    for (int o = 0;; ++o) {
      const double m = (o == 0 ? normal_interval_mass(-0.5 * r, 0.5 * r) : normal_interval_mass((o - 1) * r, o * r)) * (1.0 + 1e-12);
      if (m < tolerance * (1.0 - 1e-12) || o > s.grid.cells[static_cast<size_t>(d)]) break;
      bound[static_cast<size_t>(d)].push_back(m);
    }
  }
  for (const auto& b : bound)
    if (b.empty()) return 0.0;  // no mass ≥ tolerance on that coordinate: empty rows
  // Count the offsets (both signs) by a walk over |o| per coordinate.
  double count = 0.0;
  std::vector<size_t> at(static_cast<size_t>(k), 0);
  while (true) {
    double product = 1.0, multiplicity = 1.0;
    for (int d = 0; d < k; ++d) {
      product *= bound[static_cast<size_t>(d)][at[static_cast<size_t>(d)]];
      multiplicity *= at[static_cast<size_t>(d)] == 0 ? 1.0 : 2.0;
    }
    if (product >= tolerance * (1.0 - 1e-12)) count += multiplicity;
    int d = k - 1;
    while (d >= 0 && ++at[static_cast<size_t>(d)] == bound[static_cast<size_t>(d)].size()) at[static_cast<size_t>(d--)] = 0;
    if (d < 0) break;
  }
  return std::min({count, box, static_cast<double>(s.grid.num_cells)});
}

std::int64_t count_distinct(const std::vector<std::int32_t>& ids) {
  return ids.empty() ? 0 : *std::max_element(ids.begin(), ids.end()) + 1;
}

// The work's arrays of N × K doubles: the permuted values, ping, pong and one per shared stage key.
int work_array_count(const std::vector<std::vector<std::int32_t>>& keys) {
  int arrays = 3;
  for (size_t b = 1; b < keys.size(); ++b) {
    std::vector<int> uses(static_cast<size_t>(count_distinct(keys[b])), 0);
    for (std::int32_t k : keys[b]) ++uses[static_cast<size_t>(k)];
    for (int c : uses) arrays += c >= 2 ? 1 : 0;
  }
  return arrays;
}

// The work arrays over N cells (and the block index of those cells).
std::int64_t work_array_bytes(std::int64_t N, int K, int arrays) {
  return arrays * N * std::max(1, K) * static_cast<std::int64_t>(sizeof(double)) + N * static_cast<std::int64_t>(sizeof(std::int64_t));
}

// The state of `cell` on the block with coordinates `dims` (C order over them).
std::int64_t block_state(const Grid& grid, const std::vector<int>& dims, std::int64_t cell) {
  std::int64_t sb = 0;
  for (int d : dims)
    sb = sb * grid.cells[static_cast<size_t>(d)] + (cell / grid.strides[static_cast<size_t>(d)]) % grid.cells[static_cast<size_t>(d)];
  return sb;
}

// The share of stage b's terms that zero skipping keeps (common/abstraction/block_stage.hpp), estimated
// from the live cells: stage b runs per line o (the states of the blocks before b) over the
// source states [lo_o, hi_o) of block b between the first and the last one with a live
// cell (0 terms for a line without one), every row assumed to spread its entries evenly
// over the block's states. Σ_o (hi_o − lo_o) / (lines · S_b).
double live_stage_fraction(const BlockEstimate& e, const Grid& grid, const std::vector<std::uint8_t>& live, size_t b) {
  std::int64_t lines = 1;
  for (size_t c = 0; c < b; ++c) lines *= e.block_cells[c];
  const std::int64_t S = e.block_cells[b];
  std::vector<std::int64_t> lo(static_cast<size_t>(lines), S), hi(static_cast<size_t>(lines), 0);
  for (std::int64_t cell = 0; cell < grid.num_cells; ++cell) {
    if (!live[static_cast<size_t>(cell)]) continue;
    std::int64_t o = 0;
    for (size_t c = 0; c < b; ++c) o = o * e.block_cells[c] + block_state(grid, e.blocks[c], cell);
    const std::int64_t s = block_state(grid, e.blocks[b], cell);
    lo[static_cast<size_t>(o)] = std::min(lo[static_cast<size_t>(o)], s);
    hi[static_cast<size_t>(o)] = std::max(hi[static_cast<size_t>(o)], s + 1);
  }
  double kept = 0.0;
  for (std::int64_t o = 0; o < lines; ++o) kept += static_cast<double>(std::max<std::int64_t>(0, hi[static_cast<size_t>(o)] - lo[static_cast<size_t>(o)]));
  return kept / (static_cast<double>(lines) * static_cast<double>(S));
}

}  // namespace

BlockEstimate estimate_block_abstraction(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                                         double tolerance, int value_vectors, const std::vector<std::uint8_t>* live_cells) {
  BlockEstimate e;
  e.blocks = model_blocks(model);
  std::vector<std::vector<std::int32_t>> drive_of;
  for (const auto& dims : e.blocks) {
    const BlockSetup s = block_setup(model, grid, inputs, dims);
    e.block_cells.push_back(s.grid.num_cells);
    e.block_drives.push_back(s.drives.rows());
    e.sizes.push_back(estimate_abstraction_size(s.grid, s.model, s.drives.rows(), tolerance));
    e.row_bound.push_back(block_row_bound(s, tolerance, e.sizes.back()));
    drive_of.push_back(s.drive_of);
  }
  const auto keys = stage_keys(drive_of);
  const double K = std::max(1, value_vectors);
  std::int64_t largest = -1;
  for (size_t b = 0; b < e.blocks.size(); ++b) {
    e.stage_keys.push_back(count_distinct(keys[b]));
    e.work += static_cast<double>(e.stage_keys.back()) * static_cast<double>(grid.num_cells) * K * e.row_bound[b];
    e.bytes += e.sizes[b].bytes_bound;
    if (e.sizes[b].bytes_bound > largest) {
      largest = e.sizes[b].bytes_bound;
      e.largest_block = static_cast<int>(b);
    }
  }
  e.work_arrays = work_array_count(keys);
  e.value_vectors = value_vectors;
  e.bytes += e.work_bytes(grid.num_cells);
  e.expected_work = e.work;
  if (live_cells) {
    ensure(static_cast<std::int64_t>(live_cells->size()) == grid.num_cells, "estimate_block_abstraction: one flag per cell");
    e.expected_work = 0.0;
    for (size_t b = 0; b < e.blocks.size(); ++b) {
      e.live_fraction.push_back(live_stage_fraction(e, grid, *live_cells, b));
      e.expected_work += static_cast<double>(e.stage_keys[b]) * static_cast<double>(grid.num_cells) * K * e.row_bound[b] *
                         e.live_fraction.back();
    }
  }
  return e;
}

std::int64_t BlockAbstraction::stored_entries() const {
  std::int64_t total = 0;
  for (const Abstraction& r : rows) total += r.nonzeros();
  return total;
}

std::int64_t BlockAbstraction::bytes() const {
  std::int64_t b = static_cast<std::int64_t>(block_index.size() * sizeof(std::int64_t) + inside.size());
  for (const Abstraction& r : rows) b += r.bytes();
  return b;
}

std::int64_t BlockEstimate::work_bytes(std::int64_t cells) const { return work_array_bytes(cells, value_vectors, work_arrays); }

std::int64_t BlockAbstraction::work_bytes(int K) const { return work_array_bytes(read_cells, K, work_array_count(stage_key)); }

namespace {

// work_cells: the cells of the work arrays (the grid's; a slab: its own, the read rows come on top).
void check_block_memory(const BlockEstimate& e, std::int64_t limit, std::int64_t work_cells) {
  for (size_t b = 0; b < e.blocks.size(); ++b) {
    const AbstractionSize& z = e.sizes[b];
    if (z.bytes_bound <= limit) continue;
    std::ostringstream s;
    s << "block " << b + 1 << " of " << e.blocks.size() << " " << blocks_text({e.blocks[b]}) << " has "
      << e.block_cells[b] << " cells × " << e.block_drives[b] << " drives × up to "
      << z.nonzeros_bound / std::max<std::int64_t>(1, e.block_cells[b] * e.block_drives[b])
      << " successors per row; its rows need up to " << format_bytes(z.bytes_bound) << ", above the memory limit of "
      << format_bytes(limit) << "; use fewer cells on " << blocks_text({e.blocks[b]})
      << ", a larger abstraction.tolerance, or raise --memory-limit";
    throw Error(s.str());
  }
  std::int64_t bytes = e.work_bytes(work_cells);
  for (const AbstractionSize& z : e.sizes) bytes += z.bytes_bound;
  if (bytes > limit)
    throw Error("the block abstraction " + blocks_text(e.blocks) + " needs up to " + format_bytes(bytes) +
                " (rows and work arrays), above the memory limit of " + format_bytes(limit) +
                "; use fewer cells or inputs, or raise --memory-limit");
}

// The truncation figures per row (cell, û) of the object's cells: Π in_b − Π kept_b and Σ_b
// bound_b (a slab's maxima; the maximum over the ranks is the whole grid's, bitwise).
void block_truncation(BlockAbstraction& s, const Grid& grid, int threads) {
  const auto B = static_cast<size_t>(s.num_blocks());
  const int M = s.num_inputs();
  double worst_mass = 0.0, worst_bound = 0.0;
  const std::int64_t first = s.first_cell, end = s.first_cell + s.num_cells;
#pragma omp parallel for reduction(max : worst_mass, worst_bound) schedule(static) num_threads(threads) if (s.num_cells > 4096)
  for (std::int64_t cell = first; cell < end; ++cell) {
    if (!grid.inside[static_cast<size_t>(cell)]) continue;
    std::int64_t state[16];
    for (size_t b = 0; b < B; ++b) {
      std::int64_t sb = 0;
      for (int d : s.blocks[b])
        sb = sb * grid.cells[static_cast<size_t>(d)] + (cell / grid.strides[static_cast<size_t>(d)]) % grid.cells[static_cast<size_t>(d)];
      state[b] = sb;
    }
    for (int u = 0; u < M; ++u) {
      double in = 1.0, kept = 1.0, bound = 0.0;
      for (size_t b = 0; b < B; ++b) {
        const Abstraction& r = s.rows[b];
        const std::int32_t g = s.drive_index[b][static_cast<size_t>(u)];
        const double in_b = 1.0 - r.outside_mass(state[b], g);
        in *= in_b;
        kept *= in_b - r.truncated_mass(state[b], g);
        bound += r.truncation_bound(state[b], g);
      }
      worst_mass = std::max(worst_mass, std::max(0.0, in - kept));
      worst_bound = std::max(worst_bound, bound);
    }
  }
  s.max_truncated_mass = worst_mass;
  // The sum of B computed bounds, rounded up by its own slack.
  s.max_truncation_bound = worst_bound + rounding_slack(static_cast<std::int64_t>(B), 1);
}

}  // namespace

namespace {

// The cells a slab's contraction reads: the whole axis-0 rows that the rows of block 0's
// states in the slab reach (any drive), together with the slab's own rows. Axis 0 is the
// first coordinate of block 0, so an axis-0 row holds S_0 / N_0 consecutive block-0 states.
CellRange block_read_cells(const BlockAbstraction& s, const Grid& grid) {
  const std::int64_t row_cells = slab_row_cells(grid.cells);
  const std::int64_t state_cells = s.grid_cells / s.block_cells[0];  // cells per block-0 state
  const std::int64_t row_states = row_cells / state_cells;            // block-0 states per axis-0 row
  std::int64_t lo = s.first_cell / row_cells, hi = (s.first_cell + s.num_cells) / row_cells;
  for (const TransitionMatrix& P : s.rows[0].transitions)
    for (std::int64_t state = s.first_cell / state_cells; state < (s.first_cell + s.num_cells) / state_cells; ++state) {
      const std::int32_t begin = P.outerIndexPtr()[state], end = P.outerIndexPtr()[state + 1];
      if (begin == end) continue;
      lo = std::min<std::int64_t>(lo, P.innerIndexPtr()[begin] / row_states);
      hi = std::max<std::int64_t>(hi, P.innerIndexPtr()[end - 1] / row_states + 1);
    }
  return {lo * row_cells, hi * row_cells};
}

// The block-major index of every read cell, relative to read_first; none when it is the identity.
void set_block_index(BlockAbstraction& s, const Grid& grid) {
  std::vector<std::int64_t> block_stride(s.blocks.size(), 1);
  for (size_t b = s.blocks.size() - 1; b-- > 0;) block_stride[b] = block_stride[b + 1] * s.block_cells[b + 1];
  s.block_index.resize(static_cast<size_t>(s.read_cells));
  bool identity = true;
  for (std::int64_t cell = s.read_first; cell < s.read_first + s.read_cells; ++cell) {
    std::int64_t index = 0;
    for (size_t b = 0; b < s.blocks.size(); ++b) index += block_state(grid, s.blocks[b], cell) * block_stride[b];
    s.block_index[static_cast<size_t>(cell - s.read_first)] = index - s.read_first;
    identity = identity && index == cell;
  }
  if (identity) s.block_index = {};
}

// The rows of every block (whole, also in a slab), the drives, the slack and the stage keys.
void build_block_rows(BlockAbstraction& s, const LinearModel& model, const Grid& grid, std::int64_t memory_limit_bytes,
                      int threads) {
  std::vector<std::int64_t> terms;
  std::vector<int> factors;
  for (const auto& dims : s.blocks) {
    const BlockSetup setup = block_setup(model, grid, s.inputs, dims);
    s.rows.push_back(build_abstraction(setup.model, setup.grid, setup.drives, s.tolerance, memory_limit_bytes, std::nullopt, threads));
    s.drive_index.push_back(setup.drive_of);
    std::int64_t widest = 0;
    for (const TransitionMatrix& P : s.rows.back().transitions)
      for (Eigen::Index r = 0; r < P.outerSize(); ++r)
        widest = std::max<std::int64_t>(widest, P.outerIndexPtr()[r + 1] - P.outerIndexPtr()[r]);
    terms.push_back(widest);
    factors.push_back(static_cast<int>(dims.size()));
  }
  s.slack = contraction_rounding_slack(terms, factors);
  s.stage_key = stage_keys(s.drive_index);
  for (size_t b = 0; b < s.blocks.size(); ++b) {
    std::vector<int> uses(static_cast<size_t>(count_distinct(s.stage_key[b])), 0);
    for (std::int32_t k : s.stage_key[b]) ++uses[static_cast<size_t>(k)];
    s.key_shared.emplace_back();
    for (int c : uses) s.key_shared.back().push_back(b >= 1 && c >= 2 ? 1 : 0);
  }
}

}  // namespace

BlockAbstraction build_block_abstraction(const LinearModel& model, const Grid& grid, const Eigen::MatrixXd& inputs,
                                         double tolerance, std::int64_t memory_limit_bytes, std::optional<CellRange> rows,
                                         int requested_threads) {
  const int threads = thread_count(requested_threads);
  const CellRange range = rows.value_or(CellRange{0, grid.num_cells});
  ensure(range.first < range.end && is_whole_rows(range, grid.cells), "a block slab is whole axis-0 rows of the grid");
  const BlockEstimate e = estimate_block_abstraction(model, grid, inputs, tolerance, 1);
  if (e.blocks.size() == 1)
    throw Error("abstraction.method = \"block\": the model has one block " + blocks_text(e.blocks) +
                " (A and the noise couple every coordinate), so the block mode is the exact mode; use \"exact\" "
                "(or \"auto\")");
  ensure(e.blocks.size() <= 16, "at most 16 blocks");
  ensure(e.blocks[0][0] == 0, "block 0 holds coordinate 0 (the slabs' axis)");
  check_block_memory(e, memory_limit_bytes, range.size());
  BlockAbstraction s;
  s.inputs = inputs;
  s.tolerance = tolerance;
  s.grid_cells = grid.num_cells;
  s.first_cell = range.first;
  s.num_cells = range.size();
  s.workspace_cells = s.num_cells;
  s.blocks = e.blocks;
  s.block_cells = e.block_cells;
  s.inside.assign(grid.inside.begin() + range.first, grid.inside.begin() + range.end);
  s.all_inside = std::all_of(s.inside.begin(), s.inside.end(), [](std::uint8_t b) { return b != 0; });
  build_block_rows(s, model, grid, memory_limit_bytes, threads);
  const CellRange read = block_read_cells(s, grid);
  s.read_first = read.first;
  s.read_cells = read.size();
  set_block_index(s, grid);
  block_truncation(s, grid, threads);
  return s;
}

// zero: the flags of target (ping or pong; nullptr for a kept partial result).
std::int64_t BlockAbstraction::contract(int b, int drive, const double* source, int lanes, double* target,
                                       int threads, Work::ZeroJobs* zero) const {
  std::int64_t state_cells = 1;  // the cells of one state of block b (the blocks after it)
  for (int c = b + 1; c < num_blocks(); ++c) state_cells *= block_cells[static_cast<size_t>(c)];
  const TransitionMatrix& P = rows[static_cast<size_t>(b)].transitions[static_cast<size_t>(drive)];
  const std::int64_t S = block_cells[static_cast<size_t>(b)];
  // Stages b ≥ 1: every line of the read cells; block 0 (lines = 1): the slab's states from
  // the read ones (one process: all of them).
  BlockStageShape shape{read_cells / (S * state_cells), state_cells * lanes, 0, S, 0, S};
  if (b == 0) shape = {1, state_cells * lanes, first_cell / state_cells, (first_cell + num_cells) / state_cells,
                       read_first / state_cells, read_cells / state_cells};
  if (zero) {
    if (zero->stage != b || zero->lanes != lanes) {  // another job numbering: nothing known
      zero->stage = b;
      zero->lanes = lanes;
      zero->flags.assign(static_cast<size_t>(block_stage_jobs(shape)), 0);
    }
    shape.zero_jobs = zero->flags.data();
  }
  return block_stage(P, shape, source, target, skip_zeros && num_cells * lanes >= parallel_threshold, skip_zeros,
                     threads);
}

void BlockAbstraction::allocate_work(int K) const {
  Work& w = handle_.work;
  const auto size = static_cast<size_t>(read_cells * K);
  w.clear();
  w.K = K;
  w.values.assign(size, 0.0);
  w.ping.assign(size, 0.0);
  w.pong.assign(size, 0.0);
  w.lane_of.assign(static_cast<size_t>(K), -1);
  w.partial.resize(blocks.size());
  w.valid.resize(blocks.size());
  for (size_t b = 0; b < blocks.size(); ++b) {
    w.partial[b].resize(key_shared[b].size());
    w.valid[b].assign(key_shared[b].size(), 0);
  }
}

// Whether `values` is the array last prepared, by content: the kept lanes bit for bit and
// the dropped ones 0.
bool BlockAbstraction::same_values(const double* values, int K, int threads) const {
  const Work& w = handle_.work;
  if (!w.valid_values) return false;
  const bool permuted = !block_index.empty();
  const int L = w.lanes;
  bool same = true;
#pragma omp parallel for schedule(static) reduction(&& : same) num_threads(threads) if (read_cells * K >= parallel_threshold)
  for (std::int64_t cell = 0; cell < read_cells; ++cell) {
    const double* a = values + cell * K;
    const double* c = w.values.data() + (permuted ? block_index[static_cast<size_t>(cell)] : cell) * L;
    for (int k = 0; k < K; ++k) {
      const int j = w.lane_of[static_cast<size_t>(k)];
      same = same && (j < 0 ? a[k] == 0.0 : std::memcmp(a + k, c + j, sizeof(double)) == 0);
    }
  }
  return same;
}

void BlockAbstraction::prepare(const double* values, int K, int threads, bool unchanged) const {
  Work& w = handle_.work;
  if (w.K != K) allocate_work(K);
  // The same value array (by content, or as the caller guarantees) keeps the shared partial results.
  if ((unchanged && w.valid_values) || same_values(values, K, threads)) return;
  // The lanes: the value vectors with a non-zero entry (a zero vector's expectation is 0).
  std::vector<std::uint8_t> nonzero(static_cast<size_t>(K), skip_zeros ? 0 : 1);
  for (std::int64_t i = 0; i < read_cells * K && skip_zeros; ++i)
    if (values[i] != 0.0) nonzero[static_cast<size_t>(i % K)] = 1;
  // (Padding the lanes to whole vector registers, 7 → 8, was measured: 5 % more CPU time on
  // a bas4d-shaped grid, so the lanes are the non-zero vectors only.)
  w.lanes = 0;
  for (int k = 0; k < K; ++k) w.lane_of[static_cast<size_t>(k)] = nonzero[static_cast<size_t>(k)] ? w.lanes++ : -1;
  const int L = w.lanes;
  const bool permuted = !block_index.empty();
#pragma omp parallel for schedule(static) num_threads(threads) if (read_cells * K >= parallel_threshold)
  for (std::int64_t cell = 0; cell < read_cells; ++cell) {
    double* to = w.values.data() + (permuted ? block_index[static_cast<size_t>(cell)] : cell) * L;
    for (int k = 0; k < K; ++k)
      if (w.lane_of[static_cast<size_t>(k)] >= 0) to[w.lane_of[static_cast<size_t>(k)]] = values[cell * K + k];
  }
  w.valid_values = true;
  for (auto& v : w.valid) std::fill(v.begin(), v.end(), 0);
}

void BlockAbstraction::expectation(int input, const double* values, int K, double* out, double* /*scratch*/,
                                   int requested_threads, bool unchanged) const {
  const int threads = thread_count(requested_threads);
  Work& w = handle_.work;
  std::lock_guard<std::mutex> lock(w.mutex);
  prepare(values, K, threads, unchanged);
  const int L = w.lanes;
  if (L == 0) {  // every vector 0: so is every expectation
    std::fill(out, out + num_cells * K, 0.0);
    return;
  }
  const auto u = static_cast<size_t>(input);
  const int B = num_blocks();
  // Start after the deepest stage kept for this input's keys (stage 1 is the deepest useful one).
  const double* source = w.values.data();
  int next = B - 1;
  for (int b = 1; b < B; ++b) {
    const auto key = static_cast<size_t>(stage_key[static_cast<size_t>(b)][u]);
    if (key_shared[static_cast<size_t>(b)][key] && w.valid[static_cast<size_t>(b)][key]) {
      source = w.partial[static_cast<size_t>(b)][key].data();
      next = b - 1;
      break;
    }
  }
  for (int b = next; b >= 0; --b) {
    const auto key = static_cast<size_t>(stage_key[static_cast<size_t>(b)][u]);
    double* target;
    Work::ZeroJobs* zero = nullptr;
    if (b >= 1 && key_shared[static_cast<size_t>(b)][key]) {
      std::vector<double>& kept = w.partial[static_cast<size_t>(b)][key];
      if (kept.size() != w.values.size()) kept.assign(w.values.size(), 0.0);
      target = kept.data();
    } else {
      target = source == w.ping.data() ? w.pong.data() : w.ping.data();
      zero = target == w.ping.data() ? &w.ping_zero : &w.pong_zero;
    }
    handle_.multiply_adds += contract(b, drive_index[static_cast<size_t>(b)][u], source, L, target, threads, zero);
    if (b >= 1 && key_shared[static_cast<size_t>(b)][key]) w.valid[static_cast<size_t>(b)][key] = 1;
    source = target;
  }
  // Back to cell order and all K vectors; source cells not inside X have no row. The last
  // stage's target starts at the slab's first cell (read index `shift`; one process: 0).
  const bool permuted = !block_index.empty();
  const std::int64_t shift = first_cell - read_first;
#pragma omp parallel for schedule(static) num_threads(threads) if (num_cells * K >= parallel_threshold)
  for (std::int64_t cell = 0; cell < num_cells; ++cell) {
    double* to = out + cell * K;
    if (!all_inside && !inside[static_cast<size_t>(cell)]) {
      std::fill(to, to + K, 0.0);
      continue;
    }
    const double* from = source + (permuted ? block_index[static_cast<size_t>(cell + shift)] - shift : cell) * L;
    for (int k = 0; k < K; ++k) {
      const int j = w.lane_of[static_cast<size_t>(k)];
      to[k] = j < 0 ? 0.0 : from[j];
    }
  }
}

double BlockAbstraction::multiply_adds_done() const {
  Work& w = handle_.work;
  std::lock_guard<std::mutex> lock(w.mutex);
  return static_cast<double>(handle_.multiply_adds);
}

void BlockAbstraction::release_work(std::int64_t done) {
  Work& w = handle_.work;
  std::lock_guard<std::mutex> lock(w.mutex);
  w.clear();
  for (auto* v : {&w.values, &w.ping, &w.pong}) std::vector<double>().swap(*v);
  std::vector<std::vector<std::vector<double>>>().swap(w.partial);
  handle_.multiply_adds = done;
}

double BlockAbstraction::sweep_multiply_adds(int K) const {
  double total = 0.0;
  for (int b = 0; b < num_blocks(); ++b) {
    const auto& keys = stage_key[static_cast<size_t>(b)];
    std::vector<std::uint8_t> counted(static_cast<size_t>(count_distinct(keys)), 0);
    for (size_t u = 0; u < keys.size(); ++u) {
      if (counted[static_cast<size_t>(keys[u])]) continue;
      counted[static_cast<size_t>(keys[u])] = 1;
      const TransitionMatrix& P = rows[static_cast<size_t>(b)].transitions[static_cast<size_t>(drive_index[static_cast<size_t>(b)][u])];
      total += static_cast<double>(P.nonZeros()) * static_cast<double>(grid_cells / block_cells[static_cast<size_t>(b)]) * K;
    }
  }
  return total;
}

}  // namespace mlsr
