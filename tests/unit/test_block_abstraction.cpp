// The block mode (common/abstraction/block_abstraction.hpp) against independent truth:
//  - block detection: random permutations of block-diagonal A and noise covariances give
//    the same blocks (mapped back); one coupling entry (in A or in the covariance) merges
//    two blocks;
//  - on random 4-D (2 blocks of 2-D) and 5-D (3 blocks of 2, 1, 2 coordinates, not
//    consecutive) grids with cells outside X, every entry of expectation() lies within
//    the slack above a dense brute-force sum of exact Gaussian cell masses (test Φ) and
//    within slack + max_truncation_bound below it, and never below the exact mode's
//    sparse rows by more than the two slacks; the kept mass of every row is within the
//    truncation bound of the dense sum of exact masses;
//  - shared stages are bitwise what a fresh object computes for that input alone, also
//    after the values change in place; 1 and 2 threads give the same bits;
//  - every slab of 2, 3, 7 or N_0 processes (one axis-0 row each; docs/distributed.md),
//    given the values of its read cells only, gives the whole grid's expectation on its
//    cells bit for bit (permuted layouts, a 1-D first block, dead bands of zero values,
//    zeros skipped or not), and the slabs' truncation maxima are the whole grid's;
//  - bad input: one block (exact is the same thing), a block too large for memory.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/model/slab_partition.hpp"
#include "common/core/rounding_slack.hpp"
#include "support/test_support.hpp"

namespace mlsr {
namespace {

// Sorted blocks, each sorted: a canonical form to compare partitions.
std::vector<std::vector<int>> canonical(std::vector<std::vector<int>> blocks) {
  for (auto& b : blocks) std::sort(b.begin(), b.end());
  std::sort(blocks.begin(), blocks.end());
  return blocks;
}

// A block-diagonal A and covariance with the given blocks (dense random entries inside
// each block, A with a random zero pattern that still connects the block through A or Σ).
void block_matrices(std::mt19937_64& rng, const std::vector<std::vector<int>>& blocks, int n, Eigen::MatrixXd& A,
                    Eigen::MatrixXd& cov) {
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  A = Eigen::MatrixXd::Zero(n, n);
  cov = Eigen::MatrixXd::Zero(n, n);
  int which = 0;
  for (const auto& b : blocks) {
    for (int i : b) {
      A(i, i) = 0.5 + 0.3 * uni(rng);
      cov(i, i) = 1.0 + 0.2 * uni(rng);
    }
    // A chain through the block: by A (one direction, either), or by the covariance.
    for (size_t k = 1; k < b.size(); ++k) {
      const int i = b[k - 1], j = b[k];
      switch ((which++) % 3) {
        case 0: A(i, j) = 0.2 * uni(rng) + 0.3; break;
        case 1: A(j, i) = 0.2 * uni(rng) - 0.3; break;
        default: cov(i, j) = cov(j, i) = 0.1; break;
      }
    }
  }
}

TEST(BlockDetection, RandomPermutationsGiveTheSameBlocks) {
  std::mt19937_64 rng(31);
  const int n = 8;
  const std::vector<std::vector<int>> blocks = {{0, 1, 2}, {3}, {4, 5}, {6, 7}};
  Eigen::MatrixXd A, cov;
  block_matrices(rng, blocks, n, A, cov);
  EXPECT_EQ(canonical(find_blocks(A, cov)), canonical(blocks));
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<int> perm(static_cast<size_t>(n));  // new coordinate i is old perm[i]
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    Eigen::MatrixXd Ap(n, n), covp(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        Ap(i, j) = A(perm[static_cast<size_t>(i)], perm[static_cast<size_t>(j)]);
        covp(i, j) = cov(perm[static_cast<size_t>(i)], perm[static_cast<size_t>(j)]);
      }
    std::vector<std::vector<int>> found = find_blocks(Ap, covp);
    for (const auto& b : found) EXPECT_TRUE(std::is_sorted(b.begin(), b.end()));
    for (size_t b = 1; b < found.size(); ++b) EXPECT_LT(found[b - 1].front(), found[b].front());
    for (auto& b : found)
      for (int& i : b) i = perm[static_cast<size_t>(i)];
    EXPECT_EQ(canonical(found), canonical(blocks)) << "trial " << trial;
  }
}

TEST(BlockDetection, OneCouplingEntryMergesTwoBlocks) {
  std::mt19937_64 rng(5);
  const int n = 6;
  const std::vector<std::vector<int>> blocks = {{0, 2}, {1, 3}, {4}, {5}};
  Eigen::MatrixXd A, cov;
  block_matrices(rng, blocks, n, A, cov);
  ASSERT_EQ(canonical(find_blocks(A, cov)), canonical(blocks));
  Eigen::MatrixXd A1 = A;
  A1(3, 2) = 1e-300;  // any non-zero entry couples
  EXPECT_EQ(canonical(find_blocks(A1, cov)), canonical({{0, 1, 2, 3}, {4}, {5}}));
  Eigen::MatrixXd cov1 = cov;
  cov1(4, 0) = cov1(0, 4) = 0.01;
  EXPECT_EQ(canonical(find_blocks(A, cov1)), canonical({{0, 2, 4}, {1, 3}, {5}}));
  Eigen::MatrixXd A2 = A;
  A2(5, 4) = -0.1;
  EXPECT_EQ(canonical(find_blocks(A2, cov)), canonical({{0, 2}, {1, 3}, {4, 5}}));
  // The text names coordinates 1-based.
  EXPECT_EQ(blocks_text(find_blocks(A, cov)), "{x1, x3} {x2, x4} {x5} {x6}");
}

struct Case {
  LinearModel model;
  Grid grid;
  Eigen::MatrixXd inputs;
  double tolerance = 0;
};

// A random model whose A is block-diagonal with these blocks (coordinates not necessarily
// consecutive), diagonal noise, a random grid with ~10 % of the cells outside X.
// shared: B drives the first block only (the later blocks' stages are shared by all inputs).
// first_axis_cells > 0: that many cells on axis 0 (the slabs' axis), its noise below 1.3 cells.
Case random_case(std::mt19937_64& rng, const std::vector<std::vector<int>>& blocks, int n, int cells_per_axis, bool shared,
                 int first_axis_cells = 0) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Case c;
  c.model.A = Eigen::MatrixXd::Zero(n, n);
  for (const auto& b : blocks)
    for (int i : b)
      for (int j : b) c.model.A(i, j) = i == j ? 0.5 + 0.4 * uni(rng) : 0.5 * uni(rng) - 0.25;
  c.model.offset = Eigen::VectorXd(n);
  c.model.noise_std = Eigen::VectorXd(n);
  c.grid.lower = Eigen::VectorXd(n);
  c.grid.upper = Eigen::VectorXd(n);
  c.grid.widths = Eigen::VectorXd(n);
  for (int d = 0; d < n; ++d) {
    c.model.offset(d) = 0.4 * uni(rng) - 0.2;
    c.grid.cells.push_back(cells_per_axis + static_cast<int>(uni(rng) * 2));
    if (d == 0 && first_axis_cells > 0) c.grid.cells.back() = first_axis_cells;
    c.grid.lower(d) = -2.0 - uni(rng);
    c.grid.upper(d) = 2.0 + uni(rng);
    c.grid.widths(d) = (c.grid.upper(d) - c.grid.lower(d)) / c.grid.cells.back();
    c.model.noise_std(d) = c.grid.widths(d) * (0.3 + (d == 0 && first_axis_cells > 0 ? 1.0 : 2.0) * uni(rng));
  }
  c.model.Bw = c.model.noise_std.asDiagonal();
  c.model.C = Eigen::MatrixXd::Identity(n, n);
  c.model.frame = Eigen::MatrixXd::Identity(n, n);
  const int m = 2;
  c.model.B = Eigen::MatrixXd::Zero(n, m);
  for (int d = 0; d < n; ++d)
    for (int k = 0; k < m; ++k)
      if (!shared || std::find(blocks[0].begin(), blocks[0].end(), d) != blocks[0].end()) c.model.B(d, k) = uni(rng) - 0.5;
  c.inputs = Eigen::MatrixXd(4, m);
  for (int u = 0; u < 4; ++u)
    for (int k = 0; k < m; ++k) c.inputs(u, k) = 2.0 * uni(rng) - 1.0;
  c.grid.strides.assign(static_cast<size_t>(n), 1);
  for (int d = n - 2; d >= 0; --d)
    c.grid.strides[static_cast<size_t>(d)] = c.grid.strides[static_cast<size_t>(d + 1)] * c.grid.cells[static_cast<size_t>(d + 1)];
  c.grid.num_cells = c.grid.strides[0] * c.grid.cells[0];
  c.grid.inside.assign(static_cast<size_t>(c.grid.num_cells), 1);
  for (auto& b : c.grid.inside) b = uni(rng) < 0.1 ? 0 : 1;
  const double tolerances[] = {1e-3, 1e-6, 1e-9};
  c.tolerance = tolerances[static_cast<int>(uni(rng) * 3)];
  return c;
}

std::vector<double> random_values(const Grid& grid, int K, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<double> v(static_cast<size_t>(grid.num_cells * K));
  for (std::int64_t c = 0; c < grid.num_cells; ++c)
    for (int k = 0; k < K; ++k)
      v[static_cast<size_t>(c * K + k)] = grid.inside[static_cast<size_t>(c)] ? (uni(rng) < 0.2 ? 1.0 : uni(rng)) : 0.0;
  return v;
}

// The dense sum Σ_x' Π_d p_d(x'_d | (A c(x) + drive)_d) v(x', k) over every cell (test Φ;
// the mean of each coordinate from the full A, independently of the blocks).
std::vector<double> dense_expectation(const Case& c, int u, const std::vector<double>& v, int K) {
  const int n = c.grid.dim();
  const Eigen::VectorXd drive = c.model.B * c.inputs.row(u).transpose() + c.model.offset;
  std::vector<double> out(v.size(), 0.0);
  std::vector<std::vector<double>> p(static_cast<size_t>(n));
  for (std::int64_t x = 0; x < c.grid.num_cells; ++x) {
    if (!c.grid.inside[static_cast<size_t>(x)]) continue;
    const Eigen::VectorXd mean = c.model.A * c.grid.center(x) + drive;
    for (int d = 0; d < n; ++d) {
      p[static_cast<size_t>(d)].assign(static_cast<size_t>(c.grid.cells[static_cast<size_t>(d)]), 0.0);
      for (int j = 0; j < c.grid.cells[static_cast<size_t>(d)]; ++j) {
        const double lo = c.grid.lower(d) + j * c.grid.widths(d);
        p[static_cast<size_t>(d)][static_cast<size_t>(j)] =
            test::normal_mass((lo - mean(d)) / c.model.noise_std(d), (lo + c.grid.widths(d) - mean(d)) / c.model.noise_std(d));
      }
    }
    for (std::int64_t y = 0; y < c.grid.num_cells; ++y) {
      double w = 1.0;
      for (int d = 0; d < n; ++d)
        w *= p[static_cast<size_t>(d)][static_cast<size_t>((y / c.grid.strides[static_cast<size_t>(d)]) % c.grid.cells[static_cast<size_t>(d)])];
      for (int k = 0; k < K; ++k) out[static_cast<size_t>(x * K + k)] += w * v[static_cast<size_t>(y * K + k)];
    }
  }
  return out;
}

double exact_row_expectation(const Abstraction& a, int u, std::int64_t cell, const std::vector<double>& v, int K, int k) {
  const TransitionMatrix& P = a.transitions[static_cast<size_t>(u)];
  double sum = 0.0;
  for (TransitionMatrix::InnerIterator it(P, cell); it; ++it) sum += it.value() * v[static_cast<size_t>(it.col() * K + k)];
  return sum;
}

const std::vector<std::vector<int>> kTwoBlocks = {{0, 2}, {1, 3}};
const std::vector<std::vector<int>> kThreeBlocks = {{0, 3}, {1}, {2, 4}};

TEST(BlockKernel, WithinSlackOfADenseSumOfExactCellMassesAndNeverBelowTheExactRows) {
  std::mt19937_64 rng(77);
  int truncating = 0, checked = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const bool three = trial % 2 == 1;
    const auto& blocks = three ? kThreeBlocks : kTwoBlocks;
    const Case c = random_case(rng, blocks, three ? 5 : 4, three ? 4 : 6, trial >= 4);  // ≤ 3,125 or 2,401 cells: the dense sums stay short
    const int K = 1 + trial % 3;
    const BlockAbstraction s = build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
    ASSERT_EQ(canonical(s.blocks), canonical(blocks));
    EXPECT_FALSE(s.block_index.empty()) << "the blocks are not consecutive: a permuted layout";
    const Abstraction exact = build_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
    const std::vector<double> v = random_values(c.grid, K, 100 + static_cast<std::uint64_t>(trial));
    std::vector<double> ones(static_cast<size_t>(c.grid.num_cells));
    for (std::int64_t x = 0; x < c.grid.num_cells; ++x) ones[static_cast<size_t>(x)] = c.grid.inside[static_cast<size_t>(x)];
    std::vector<double> out(v.size()), kept(ones.size()), scratch(v.size());
    if (s.max_truncation_bound > 1e-9) ++truncating;
    for (int u = 0; u < s.num_inputs(); ++u) {
      s.expectation(u, v.data(), K, out.data(), scratch.data());
      const std::vector<double> dense = dense_expectation(c, u, v, K);
      for (std::int64_t x = 0; x < c.grid.num_cells; ++x)
        for (int k = 0; k < K; ++k) {
          const double e = out[static_cast<size_t>(x * K + k)], d = dense[static_cast<size_t>(x * K + k)];
          ASSERT_LE(e, d + s.slack + 1e-15) << "trial " << trial << " u " << u << " cell " << x;
          ASSERT_GE(e, d - s.slack - s.max_truncation_bound - 1e-15) << "trial " << trial << " cell " << x;
          const std::int64_t nnz = exact.transitions[static_cast<size_t>(u)].outerIndexPtr()[x + 1] -
                                   exact.transitions[static_cast<size_t>(u)].outerIndexPtr()[x];
          ASSERT_GE(e, exact_row_expectation(exact, u, x, v, K, k) - s.slack - rounding_slack(nnz, c.grid.dim()))
              << "trial " << trial << " cell " << x;
          ++checked;
        }
      // The kept mass of each row against the dense sum of exact masses (v = 1 inside X).
      s.expectation(u, ones.data(), 1, kept.data(), scratch.data());
      const std::vector<double> total = dense_expectation(c, u, ones, 1);
      for (std::int64_t x = 0; x < c.grid.num_cells; ++x) {
        ASSERT_LE(total[static_cast<size_t>(x)] - kept[static_cast<size_t>(x)], s.max_truncation_bound + s.slack + 1e-15);
        ASSERT_LE(kept[static_cast<size_t>(x)], total[static_cast<size_t>(x)] + s.slack + 1e-15);
      }
    }
  }
  EXPECT_GT(truncating, 0) << "some case must truncate";
  EXPECT_GT(checked, 10000);
}

TEST(BlockKernel, SharedStagesAndThreadsGiveTheSameBits) {
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 2; ++trial) {
    const bool three = trial == 1;
    const Case c = random_case(rng, three ? kThreeBlocks : kTwoBlocks, three ? 5 : 4, 6, true);
    BlockAbstraction s = build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
    // B drives the first block only: every later stage is shared by all inputs.
    for (int b = 1; b < s.num_blocks(); ++b)
      for (int u = 0; u < s.num_inputs(); ++u) EXPECT_EQ(s.stage_key[static_cast<size_t>(b)][static_cast<size_t>(u)], 0);
    const int K = 3;
    std::vector<double> v = random_values(c.grid, K, 9);
    std::vector<double> out(v.size()), alone(v.size()), scratch(v.size());
    s.parallel_threshold = 0;  // every stage threaded
    for (int round = 0; round < 2; ++round) {
      for (int u = s.num_inputs() - 1; u >= 0; --u) {
        omp_set_num_threads(1 + (u % 2));
        s.expectation(u, v.data(), K, out.data(), scratch.data());
        const BlockAbstraction fresh = s;  // a copy starts with empty work arrays
        omp_set_num_threads(2 - (u % 2));
        fresh.expectation(u, v.data(), K, alone.data(), scratch.data());
        ASSERT_EQ(std::memcmp(out.data(), alone.data(), out.size() * sizeof(double)), 0) << "trial " << trial << " u " << u;
      }
      for (size_t k = 0; k < v.size(); k += 7) v[k] *= 0.5;  // in place: the cache compares contents
    }
    omp_set_num_threads(omp_get_num_procs());
  }
}

TEST(BlockKernel, CountsItsWorkAndTheEstimateBoundsIt) {
  std::mt19937_64 rng(3);
  for (bool shared : {false, true}) {
    const Case c = random_case(rng, kThreeBlocks, 5, 5, shared);
    const BlockAbstraction s = build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
    const int K = 2;
    const BlockEstimate e = estimate_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, K);
    EXPECT_GE(e.work, s.sweep_multiply_adds(K));
    EXPECT_GE(e.bytes, s.bytes());
    double unshared = 0.0;
    for (int b = 0; b < s.num_blocks(); ++b)
      for (int u = 0; u < s.num_inputs(); ++u)
        unshared += static_cast<double>(s.rows[static_cast<size_t>(b)]
                                            .transitions[static_cast<size_t>(s.drive_index[static_cast<size_t>(b)][static_cast<size_t>(u)])]
                                            .nonZeros()) *
                    static_cast<double>(s.num_cells / s.block_cells[static_cast<size_t>(b)]) * K;
    if (shared)
      EXPECT_LT(s.sweep_multiply_adds(K), unshared) << "the shared stages run once";
    else
      EXPECT_EQ(s.sweep_multiply_adds(K), unshared);
  }
}

// The values of random_values with a dead band (the axis-0 rows below a third, and the cells
// of one block-1 coordinate's lower half: zeros that the stages skip) .
std::vector<double> banded_values(const Case& c, int K, std::uint64_t seed) {
  std::vector<double> v = random_values(c.grid, K, seed);
  const int d = c.grid.dim() - 1;
  for (std::int64_t x = 0; x < c.grid.num_cells; ++x) {
    const std::int64_t row = x / c.grid.strides[0], last = (x / c.grid.strides[static_cast<size_t>(d)]) % c.grid.cells[static_cast<size_t>(d)];
    if (3 * row < c.grid.cells[0] || 2 * last < c.grid.cells[static_cast<size_t>(d)])
      for (int k = 0; k < K; ++k) v[static_cast<size_t>(x * K + k)] = 0.0;
  }
  return v;
}

TEST(BlockKernel, EverySlabIsBitwiseTheWholeGridOnItsCells) {
  std::mt19937_64 rng(29);
  const std::vector<std::vector<std::vector<int>>> shapes = {kTwoBlocks, kThreeBlocks, {{0}, {1, 2}}};
  int slabs = 0, halo = 0;
  for (size_t shape = 0; shape < shapes.size(); ++shape)
    for (bool skip : {true, false}) {
      const auto& blocks = shapes[shape];
      const int n = shape == 1 ? 5 : shape == 0 ? 4 : 3;
      const Case c = random_case(rng, blocks, n, shape == 2 ? 8 : 5, shape == 0 && skip, shape == 1 ? 0 : 30);
      const int K = 2 + static_cast<int>(shape);
      const std::vector<double> v = banded_values(c, K, 40 + shape);
      BlockAbstraction whole = build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
      whole.skip_zeros = skip;
      std::vector<double> scratch(v.size());
      std::vector<std::vector<double>> one(static_cast<size_t>(whole.num_inputs()), std::vector<double>(v.size()));
      for (int u = 0; u < whole.num_inputs(); ++u) whole.expectation(u, v.data(), K, one[static_cast<size_t>(u)].data(), scratch.data());
      const std::int64_t row_cells = slab_row_cells(c.grid.cells);
      for (int ranks : {2, 3, shape == 1 ? c.grid.cells[0] : 7}) {  // shape 1: one axis-0 row per slab
        double mass = 0.0, bound = 0.0;
        for (int r = 0; r < ranks; ++r) {
          const CellRange slab = slab_of(c.grid.cells, r, ranks);
          BlockAbstraction part = build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32, slab);
          part.skip_zeros = skip;
          part.parallel_threshold = r % 2 == 0 ? 0 : part.parallel_threshold;  // threaded and serial slabs
          ASSERT_EQ(part.num_cells, slab.size());
          ASSERT_LE(part.read_first, slab.first);
          ASSERT_GE(part.read_first + part.read_cells, slab.end);
          ASSERT_EQ(part.read_first % row_cells, 0);
          ASSERT_EQ(part.read_cells % row_cells, 0);
          halo += part.read_cells > slab.size() && part.read_cells < c.grid.num_cells ? 1 : 0;
          mass = std::max(mass, part.max_truncated_mass);
          bound = std::max(bound, part.max_truncation_bound);
          EXPECT_EQ(part.slack, whole.slack);
          std::vector<double> out(static_cast<size_t>(slab.size() * K));
          for (int u = 0; u < whole.num_inputs(); ++u) {
            part.expectation(u, v.data() + part.read_first * K, K, out.data(), scratch.data());
            ASSERT_EQ(std::memcmp(out.data(), one[static_cast<size_t>(u)].data() + slab.first * K, out.size() * sizeof(double)), 0)
                << "blocks " << blocks_text(blocks) << ", slab " << r << " of " << ranks << ", input " << u
                << (skip ? "" : ", every term");
          }
          ++slabs;
        }
        EXPECT_EQ(mass, whole.max_truncated_mass);
        EXPECT_EQ(bound, whole.max_truncation_bound);
      }
    }
  EXPECT_GT(slabs, 40);
  EXPECT_GT(halo, 0) << "some slab must read rows beyond its own and not the whole grid";
}

TEST(BlockAbstraction, OneBlockIsRefusedNamingExact) {
  std::mt19937_64 rng(1);
  const Case c = random_case(rng, {{0, 1, 2}}, 3, 5, false);
  try {
    build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
    FAIL() << "one block must be refused";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("one block {x1, x2, x3}"), std::string::npos) << what;
    EXPECT_NE(what.find("\"exact\""), std::string::npos) << what;
  }
}

TEST(BlockAbstraction, ABlockTooLargeForMemoryIsNamedWithItsSize) {
  std::mt19937_64 rng(2);
  Case c = random_case(rng, kTwoBlocks, 4, 6, false);
  const BlockEstimate e = estimate_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, 1);
  const std::int64_t limit = std::max(e.sizes[0].bytes_bound, e.sizes[1].bytes_bound) - 1;
  try {
    build_block_abstraction(c.model, c.grid, c.inputs, c.tolerance, limit);
    FAIL() << "a block above the limit must be refused";
  } catch (const Error& err) {
    const std::string what = err.what();
    const int b = e.largest_block;
    EXPECT_NE(what.find("block " + std::to_string(b + 1) + " of 2 " + blocks_text({e.blocks[static_cast<size_t>(b)]})),
              std::string::npos)
        << what;
    EXPECT_NE(what.find(std::to_string(e.block_cells[static_cast<size_t>(b)]) + " cells"), std::string::npos) << what;
    EXPECT_NE(what.find("memory limit"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace mlsr
