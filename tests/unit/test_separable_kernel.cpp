// The separable kernel (common/abstraction/separable_abstraction.hpp) against independent truth:
//  - on random small 2-D and 3-D grids (random diagonal A, B with and without the
//    structure that shares stages, offsets, noise, tolerances, cells outside X), every
//    entry of expectation() lies within the rounding slack above a dense brute-force sum
//    of exact Gaussian cell masses (our own Φ) and within slack + max_truncation_bound
//    below it: truncation only removes mass, and the removed mass is accounted;
//  - with the scaled per-axis threshold it is never below the exact mode's sparse rows
//    (which keep a subset of the product entries) by more than the two slacks;
//  - the unscaled threshold ("tolerance") keeps every factor the scaled one keeps, with the
//    same mass, so its expectation is never below the scaled one's by more than the two
//    slacks, never above the dense sum, and its truncation bound is not larger;
//  - shared stages give bitwise the unshared result, also when the value array is
//    changed in place between calls (the cache compares contents, not addresses);
//  - 1 vs 2 threads and every slab of 2 and 3 processes vs the whole grid: bitwise.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/model/slab_partition.hpp"
#include "support/test_support.hpp"

namespace mlsr {
namespace {

struct Case {
  LinearModel model;
  Grid grid;
  Eigen::MatrixXd inputs;
  double tolerance = 0;
};

// A random diagonal model on a random grid. shared_structure: B diagonal and the inputs a
// product grid, so the drive on every axis takes few values (stages are shared);
// otherwise B is a dense random matrix (every input its own stage group).
Case random_case(std::mt19937_64& rng, int n, bool shared_structure) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Case c;
  c.model.A = Eigen::MatrixXd::Zero(n, n);
  c.model.offset = Eigen::VectorXd(n);
  c.model.noise_std = Eigen::VectorXd(n);
  c.grid.cells.resize(static_cast<size_t>(n));
  c.grid.lower = Eigen::VectorXd(n);
  c.grid.upper = Eigen::VectorXd(n);
  c.grid.widths = Eigen::VectorXd(n);
  for (int d = 0; d < n; ++d) {
    c.model.A(d, d) = 0.5 + 0.6 * uni(rng);
    c.model.offset(d) = 0.4 * uni(rng) - 0.2;
    c.grid.cells[static_cast<size_t>(d)] = (n == 2 ? 9 : 5) + static_cast<int>(uni(rng) * (n == 2 ? 14 : 5));
    c.grid.lower(d) = -2.0 - uni(rng);
    c.grid.upper(d) = 2.0 + uni(rng);
    c.grid.widths(d) = (c.grid.upper(d) - c.grid.lower(d)) / c.grid.cells[static_cast<size_t>(d)];
    // From a fraction of a cell to several cells.
    c.model.noise_std(d) = c.grid.widths(d) * (0.3 + 3.0 * uni(rng));
  }
  c.model.Bw = c.model.noise_std.asDiagonal();
  c.model.C = Eigen::MatrixXd::Identity(n, n);
  c.model.frame = Eigen::MatrixXd::Identity(n, n);
  const int m = n;
  if (shared_structure) {
    c.model.B = Eigen::MatrixXd::Zero(n, m);
    for (int d = 0; d < n; ++d) c.model.B(d, d) = 0.3 + 0.5 * uni(rng);
    // A 3 × 2 (× 2) product grid of inputs.
    const int M = n == 2 ? 6 : 12;
    c.inputs = Eigen::MatrixXd(M, m);
    for (int u = 0; u < M; ++u) {
      c.inputs(u, 0) = -1.0 + (u / (M / 3));
      for (int d = 1; d < m; ++d) c.inputs(u, d) = ((u >> (d - 1)) & 1) ? 1.0 : -1.0;
    }
  } else {
    c.model.B = Eigen::MatrixXd(n, m);
    for (int r = 0; r < n; ++r)
      for (int k = 0; k < m; ++k) c.model.B(r, k) = uni(rng) - 0.5;
    c.inputs = Eigen::MatrixXd(5, m);
    for (int u = 0; u < 5; ++u)
      for (int k = 0; k < m; ++k) c.inputs(u, k) = 2.0 * uni(rng) - 1.0;
  }
  c.grid.strides.assign(static_cast<size_t>(n), 1);
  for (int d = n - 2; d >= 0; --d)
    c.grid.strides[static_cast<size_t>(d)] = c.grid.strides[static_cast<size_t>(d + 1)] * c.grid.cells[static_cast<size_t>(d + 1)];
  c.grid.num_cells = c.grid.strides[0] * c.grid.cells[0];
  c.grid.inside.assign(static_cast<size_t>(c.grid.num_cells), 1);
  for (auto& b : c.grid.inside) b = uni(rng) < 0.1 ? 0 : 1;
  const double tolerances[] = {1e-3, 1e-6, 1e-9, 1e-12};
  c.tolerance = tolerances[static_cast<int>(uni(rng) * 4)];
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

// The dense sum Σ_x' Π_d P_d(x'_d | x, u) v(x', k) over every cell, with our own Φ.
std::vector<double> dense_expectation(const Case& c, int u, const std::vector<double>& v, int K) {
  const int n = c.grid.dim();
  const Eigen::VectorXd drive = c.model.B * c.inputs.row(u).transpose() + c.model.offset;
  // Per axis the full 1-D mass table p_d(k' | k).
  std::vector<Eigen::MatrixXd> p;
  for (int d = 0; d < n; ++d) {
    const int cells = c.grid.cells[static_cast<size_t>(d)];
    Eigen::MatrixXd t(cells, cells);
    for (int k = 0; k < cells; ++k) {
      const double mean = c.model.A(d, d) * (c.grid.lower(d) + (k + 0.5) * c.grid.widths(d)) + drive(d);
      for (int j = 0; j < cells; ++j) {
        const double lo = c.grid.lower(d) + j * c.grid.widths(d);
        t(k, j) = test::normal_mass((lo - mean) / c.model.noise_std(d), (lo + c.grid.widths(d) - mean) / c.model.noise_std(d));
      }
    }
    p.push_back(t);
  }
  std::vector<double> out(v.size(), 0.0);
  for (std::int64_t x = 0; x < c.grid.num_cells; ++x) {
    if (!c.grid.inside[static_cast<size_t>(x)]) continue;
    for (std::int64_t y = 0; y < c.grid.num_cells; ++y) {
      double w = 1.0;
      for (int d = 0; d < n; ++d) {
        const auto s = c.grid.strides[static_cast<size_t>(d)];
        const int cells = c.grid.cells[static_cast<size_t>(d)];
        w *= p[static_cast<size_t>(d)](static_cast<int>((x / s) % cells), static_cast<int>((y / s) % cells));
      }
      for (int k = 0; k < K; ++k) out[static_cast<size_t>(x * K + k)] += w * v[static_cast<size_t>(y * K + k)];
    }
  }
  return out;
}

SeparableAbstraction build(const Case& c, SeparableOptions options = {}, std::optional<CellRange> rows = std::nullopt) {
  return build_separable_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32, rows, options);
}

TEST(SeparableKernel, WithinSlackOfADenseSumOfExactCellMasses) {
  std::mt19937_64 rng(2024);
  int cases = 0, shared_cases = 0, truncating = 0;
  for (int trial = 0; trial < 16; ++trial) {
    const int n = trial % 4 < 2 ? 2 : 3;
    const bool structure = trial % 2 == 0;
    const Case c = random_case(rng, n, structure);
    const int K = 1 + trial % 3;
    const SeparableAbstraction s = build(c);
    if (structure) {
      // The drive on axes ≥ 1 takes 2 values per axis: 2^(n−1) stage groups.
      EXPECT_EQ(s.num_stage_groups, 1 << (n - 1)) << "trial " << trial;
      ++shared_cases;
    } else {
      EXPECT_EQ(s.num_stage_groups, s.num_inputs()) << "trial " << trial;
    }
    const std::vector<double> v = random_values(c.grid, K, 100 + static_cast<std::uint64_t>(trial));
    std::vector<double> out(v.size()), scratch(v.size());
    // The oracle's own rounding: N terms of n factors.
    const double oracle = rounding_slack(c.grid.num_cells, n);
    double worst_above = -1.0, worst_below = 0.0;
    for (int u = 0; u < s.num_inputs(); ++u) {
      s.expectation(u, v.data(), K, out.data(), scratch.data());
      const std::vector<double> dense = dense_expectation(c, u, v, K);
      for (size_t k = 0; k < v.size(); ++k) {
        worst_above = std::max(worst_above, out[k] - dense[k]);
        worst_below = std::max(worst_below, dense[k] - out[k]);
        ASSERT_LE(out[k], dense[k] + s.slack + oracle) << "trial " << trial << " u " << u << " entry " << k;
        ASSERT_GE(out[k], dense[k] - s.slack - oracle - s.max_truncation_bound)
            << "trial " << trial << " u " << u << " entry " << k;
      }
    }
    if (s.max_truncation_bound > 1e-9) {
      ++truncating;
      // The bound is not vacuous: some entry really lost mass, less than the bound.
      EXPECT_GT(worst_below, 0.01 * s.max_truncation_bound) << "trial " << trial;
    }
    EXPECT_LT(s.max_truncation_bound, 0.1) << "trial " << trial;
    ++cases;
  }
  EXPECT_EQ(cases, 16);
  EXPECT_EQ(shared_cases, 8);
  EXPECT_GE(truncating, 4) << "the truncation path must be exercised";
}

TEST(SeparableKernel, ScaledAxisThresholdKeepsEveryEntryOfTheExactMode) {
  std::mt19937_64 rng(77);
  int narrowed = 0;
  for (int trial = 0; trial < 8; ++trial) {
    Case c = random_case(rng, trial % 2 == 0 ? 2 : 3, trial % 4 < 2);
    c.tolerance = trial % 3 == 0 ? 1e-3 : 1e-5;
    const SeparableAbstraction scaled = build(c, {true, true});
    const SeparableAbstraction plain = build(c, {false, true});
    const Abstraction exact = build_abstraction(c.model, c.grid, c.inputs, c.tolerance, std::int64_t{1} << 32);
    narrowed += scaled.factor_entries() < plain.factor_entries();
    const int K = 2;
    const std::vector<double> v = random_values(c.grid, K, 500 + static_cast<std::uint64_t>(trial));
    std::vector<double> out(v.size()), scratch(v.size());
    for (int u = 0; u < scaled.num_inputs(); ++u) {
      scaled.expectation(u, v.data(), K, out.data(), scratch.data());
      const TransitionMatrix& P = exact.transitions[static_cast<size_t>(u)];
      for (std::int64_t cell = 0; cell < c.grid.num_cells; ++cell) {
        double e[2] = {0.0, 0.0};
        std::int64_t terms = 0;
        for (TransitionMatrix::InnerIterator it(P, cell); it; ++it, ++terms)
          for (int k = 0; k < K; ++k) e[k] += it.value() * v[static_cast<size_t>(it.col() * K + k)];
        for (int k = 0; k < K; ++k)
          ASSERT_GE(out[static_cast<size_t>(cell * K + k)], e[k] - scaled.slack - rounding_slack(terms, c.grid.dim()))
              << "trial " << trial << " u " << u << " cell " << cell;
      }
    }
  }
  EXPECT_GE(narrowed, 4) << "the scaled threshold must drop factors in most cases";
}

// abstraction.separable_threshold = "tolerance" against "scaled" on the same cases. Truth:
// the tolerance rows hold every scaled factor (same bits), so with values ≥ 0 the exact sums
// satisfy scaled ≤ tolerance ≤ dense; the computed ones within their slacks.
TEST(SeparableKernel, ToleranceThresholdKeepsEveryScaledFactorAndNeverLowersTheExpectation) {
  std::mt19937_64 rng(31337);
  int wider = 0, raised = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const int n = trial % 2 == 0 ? 2 : 3;
    Case c = random_case(rng, n, trial % 4 < 2);
    c.tolerance = trial % 3 == 0 ? 1e-3 : 1e-5;
    const SeparableAbstraction scaled = build(c, {true, true});
    const SeparableAbstraction plain = build(c, {false, true});
    for (int d = 0; d < n; ++d) {
      EXPECT_EQ(plain.axis_tolerance[static_cast<size_t>(d)], c.tolerance);
      EXPECT_GT(scaled.axis_tolerance[static_cast<size_t>(d)], c.tolerance);
    }
    // Row by row: the tolerance row's kept range contains the scaled one's, and on it every
    // scaled factor is there with the same bits (a 0 inside the scaled range may be kept).
    for (int u = 0; u < scaled.num_inputs(); ++u)
      for (int d = 0; d < n; ++d)
        for (int k = 0; k < c.grid.cells[static_cast<size_t>(d)]; ++k) {
          const auto rs = static_cast<size_t>(scaled.row_base[static_cast<size_t>(u * n + d)] + k);
          const auto rp = static_cast<size_t>(plain.row_base[static_cast<size_t>(u * n + d)] + k);
          ASSERT_LE(plain.first[rp], scaled.first[rs]) << "trial " << trial;
          ASSERT_GE(plain.first[rp] + plain.count[rp], scaled.first[rs] + scaled.count[rs]) << "trial " << trial;
          for (std::int32_t j = 0; j < scaled.count[rs]; ++j) {
            const double ms = scaled.masses[static_cast<size_t>(scaled.offset[rs] + j)];
            const double mp =
                plain.masses[static_cast<size_t>(plain.offset[rp] + scaled.first[rs] - plain.first[rp] + j)];
            if (ms != 0.0) {
              ASSERT_EQ(mp, ms) << "trial " << trial << " u " << u << " d " << d << " k " << k;
            }
            ASSERT_GE(mp, ms);
          }
        }
    EXPECT_GE(plain.factor_entries(), scaled.factor_entries());
    wider += plain.factor_entries() > scaled.factor_entries();
    EXPECT_LE(plain.max_truncation_bound, scaled.max_truncation_bound * (1.0 + 1e-12) + 1e-15) << "trial " << trial;
    const int K = 2;
    const std::vector<double> v = random_values(c.grid, K, 700 + static_cast<std::uint64_t>(trial));
    std::vector<double> a(v.size()), b(v.size()), scratch(v.size());
    const double oracle = rounding_slack(c.grid.num_cells, n);
    bool gained = false;
    for (int u = 0; u < scaled.num_inputs(); ++u) {
      scaled.expectation(u, v.data(), K, a.data(), scratch.data());
      plain.expectation(u, v.data(), K, b.data(), scratch.data());
      const std::vector<double> dense = dense_expectation(c, u, v, K);
      for (size_t e = 0; e < v.size(); ++e) {
        ASSERT_GE(b[e], a[e] - scaled.slack - plain.slack) << "trial " << trial << " u " << u << " entry " << e;
        ASSERT_LE(b[e], dense[e] + plain.slack + oracle) << "trial " << trial << " u " << u << " entry " << e;
        ASSERT_GE(b[e], dense[e] - plain.slack - oracle - plain.max_truncation_bound)
            << "trial " << trial << " u " << u << " entry " << e;
        gained = gained || b[e] > a[e] + 1e-9;
      }
    }
    raised += gained;
  }
  // Not vacuous: the tolerance rows are wider, and kept mass shows, in most cases.
  EXPECT_GE(wider, 7);
  EXPECT_GE(raised, 5);
}

TEST(SeparableKernel, SharedStagesAreBitwiseTheUnsharedOnesAndFollowTheValues) {
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 4; ++trial) {
    const Case c = random_case(rng, trial < 2 ? 2 : 3, true);
    const SeparableAbstraction shared = build(c);
    const SeparableAbstraction unshared = build(c, {false, false});
    ASSERT_LT(shared.num_stage_groups, shared.num_inputs());
    const int K = 3;
    std::vector<double> v = random_values(c.grid, K, 31 + static_cast<std::uint64_t>(trial));
    std::vector<double> a(v.size()), b(v.size()), scratch(v.size());
    // Inputs in a scrambled order, the values changed in place (same address) in between.
    std::vector<int> order;
    for (int round = 0; round < 3; ++round)
      for (int u = 0; u < shared.num_inputs(); ++u) order.push_back((u * 5 + round) % shared.num_inputs());
    for (size_t step = 0; step < order.size(); ++step) {
      if (step % 4 == 3) v[(step * 7919) % v.size()] *= 0.5;  // one entry: a stale cache would show
      const int u = order[step];
      shared.expectation(u, v.data(), K, a.data(), scratch.data());
      unshared.expectation(u, v.data(), K, b.data(), scratch.data());
      ASSERT_EQ(a, b) << "trial " << trial << " step " << step << " u " << u;
    }
    // A copy starts with an empty cache and gives the same.
    const SeparableAbstraction copy = shared;
    copy.expectation(order.back(), v.data(), K, b.data(), scratch.data());
    EXPECT_EQ(a, b);
  }
}

TEST(SeparableKernel, OneAndTwoThreadsAndEverySlabAreBitwiseTheWholeGrid) {
  std::mt19937_64 rng(4242);
  const int saved = omp_get_max_threads();
  for (int trial = 0; trial < 4; ++trial) {
    const Case c = random_case(rng, trial < 2 ? 2 : 3, trial % 2 == 0);
    SeparableAbstraction whole = build(c);
    whole.parallel_threshold = 0;
    const int K = 4;
    const std::vector<double> v = random_values(c.grid, K, 900 + static_cast<std::uint64_t>(trial));
    std::vector<double> one(v.size()), two(v.size()), scratch(v.size());
    for (int u = 0; u < whole.num_inputs(); ++u) {
      omp_set_num_threads(1);
      whole.expectation(u, v.data(), K, one.data(), scratch.data());
      omp_set_num_threads(2);
      whole.expectation(u, v.data(), K, two.data(), scratch.data());
      omp_set_num_threads(saved);
      ASSERT_EQ(one, two) << "trial " << trial << " u " << u;
      const std::int64_t row_cells = slab_row_cells(c.grid.cells);
      for (int ranks : {2, 3}) {
        if (c.grid.cells[0] < ranks) continue;
        for (int r = 0; r < ranks; ++r) {
          const CellRange slab = slab_of(c.grid.cells, r, ranks);
          SeparableAbstraction part = build(c, {}, slab);
          part.parallel_threshold = 0;
          const std::vector<double> read(v.begin() + part.read_first_row * row_cells * K,
                                         v.begin() + (part.read_first_row + part.read_rows) * row_cells * K);
          std::vector<double> out(static_cast<size_t>(part.workspace_cells * K)), work(out.size());
          omp_set_num_threads(2);
          part.expectation(u, read.data(), K, out.data(), work.data());
          omp_set_num_threads(saved);
          for (std::int64_t k = 0; k < slab.size() * K; ++k)
            ASSERT_EQ(out[static_cast<size_t>(k)], one[static_cast<size_t>(slab.first * K + k)])
                << "trial " << trial << " u " << u << " rank " << r << "/" << ranks << " entry " << k;
        }
      }
    }
  }
}

}  // namespace
}  // namespace mlsr
