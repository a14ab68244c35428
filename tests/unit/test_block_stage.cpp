// The block mode's zero skipping (common/abstraction/block_stage.hpp and the value-vector lanes of
// common/abstraction/block_abstraction.hpp) against the kernel that computes every term:
//  - block_stage = block_stage_dense bit for bit on random sparse rows (ascending columns)
//    with zero lines, zero ranges at both ends of a line, scattered zeros and zero lanes,
//    for inner lengths 1 … 8, 9, 64, 65 and 150, serial and threaded; it counts fewer
//    multiply-adds when zeros are skipped and exactly the dense count when there are none;
//  - BlockAbstraction::expectation with skip_zeros (the default) = with skip_zeros false,
//    bit for bit, on 2 blocks of 2-D and 3 blocks of 2, 1, 2 coordinates, values zero
//    outside a box (as a safety DP's) with some value vectors all zero, 1 and 2 threads,
//    the values changed in place between calls;
//  - the whole block DP (two layers, three DFAs) gives the same bits either way and skips
//    work (multiply_adds_done below the structure's count);
//  - the estimate with live cells: all live = the structure's count, none = 0, a box of
//    live cells a share of it;
//  - every kernel path (register blocks of rows, pairs of lines, vector loads past a state's
//    lanes, the rows that reach the source's end, tiles and their short last tile) gives the
//    bits of the stage's definition, one chain per entry in column order, fused or not.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/block_stage.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

// S × S rows with a band of random width around a random centre (columns ascending).
TransitionMatrix random_rows(std::mt19937_64& rng, int S) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<Eigen::Triplet<double, std::int32_t>> entries;
  for (int s = 0; s < S; ++s) {
    const int centre = static_cast<int>(uni(rng) * S), half = 1 + static_cast<int>(uni(rng) * 6);
    for (int c = std::max(0, centre - half); c <= std::min(S - 1, centre + half); ++c)
      if (uni(rng) < 0.8) entries.emplace_back(s, c, uni(rng) / (2 * half + 1));
  }
  TransitionMatrix P(S, S);
  P.setFromTriplets(entries.begin(), entries.end());
  P.makeCompressed();
  return P;
}

// lines × S × inner values in [0, 1] with the zero patterns of a DP's values.
std::vector<double> patterned_values(std::mt19937_64& rng, std::int64_t lines, std::int64_t S, std::int64_t inner) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<double> v(static_cast<size_t>(lines * S * inner));
  const std::int64_t dead_lane = static_cast<std::int64_t>(uni(rng) * static_cast<double>(inner));
  for (std::int64_t o = 0; o < lines; ++o) {
    const bool zero_line = uni(rng) < 0.3;
    const std::int64_t lo = static_cast<std::int64_t>(uni(rng) * static_cast<double>(S) / 2);
    const std::int64_t hi = S - static_cast<std::int64_t>(uni(rng) * static_cast<double>(S) / 2);
    for (std::int64_t s = 0; s < S; ++s)
      for (std::int64_t i = 0; i < inner; ++i) {
        const bool zero = zero_line || s < lo || s >= hi || (inner > 1 && i == dead_lane) || uni(rng) < 0.1;
        v[static_cast<size_t>((o * S + s) * inner + i)] = zero ? 0.0 : (uni(rng) < 0.2 ? 1.0 : uni(rng));
      }
  }
  return v;
}

TEST(BlockStage, SkippingZerosChangesNoBitAndCountsLessWork) {
  std::mt19937_64 rng(2024);
  for (std::int64_t inner : {1, 2, 3, 4, 5, 6, 7, 8, 9, 64, 65, 150}) {
    const int S = 23 + static_cast<int>(inner % 7);
    const TransitionMatrix P = random_rows(rng, S);
    const std::int64_t lines = 1 + inner % 4;
    const std::vector<double> v = patterned_values(rng, lines, S, inner);
    std::vector<double> dense(v.size(), -1.0), skipped(v.size(), -2.0), threaded(v.size(), -3.0);
    const std::int64_t all = block_stage_dense(P, lines, inner, v.data(), dense.data());
    EXPECT_EQ(all, P.nonZeros() * lines * inner);
    const std::int64_t done = block_stage(P, lines, inner, v.data(), skipped.data(), false);
    omp_set_num_threads(2);
    const std::int64_t done2 = block_stage(P, lines, inner, v.data(), threaded.data(), true);
    omp_set_num_threads(omp_get_num_procs());
    ASSERT_EQ(std::memcmp(dense.data(), skipped.data(), v.size() * sizeof(double)), 0) << "inner " << inner;
    ASSERT_EQ(std::memcmp(dense.data(), threaded.data(), v.size() * sizeof(double)), 0) << "inner " << inner;
    EXPECT_EQ(done, done2) << "the count does not depend on the threads";
    EXPECT_LT(done, all) << "inner " << inner << ": the zero ranges must be skipped";
    // Without zeros nothing is skipped.
    std::vector<double> full(v.size());
    for (size_t k = 0; k < full.size(); ++k) full[k] = 0.5 + 0.25 * static_cast<double>(k % 3);
    EXPECT_EQ(block_stage(P, lines, inner, full.data(), skipped.data(), false), all);
  }
}

// zero_jobs: one target buffer through a run of stages on sources with changing zero lines;
// the jobs that skip rewriting their zeros leave the bits of a stage into a fresh buffer.
TEST(BlockStage, KnownZeroJobsSkipTheirWriteAndChangeNoBit) {
  std::mt19937_64 rng(34);
  for (std::int64_t inner : {2, 7, 65}) {
    const int S = 29;
    const TransitionMatrix P = random_rows(rng, S);
    const std::int64_t lines = 9;
    BlockStageShape shape = whole_block_stage(P, lines, inner);
    std::vector<std::uint8_t> flags(static_cast<size_t>(block_stage_jobs(shape)), 0);
    shape.zero_jobs = flags.data();
    std::vector<double> target(static_cast<size_t>(lines * S * inner), -5.0);
    int skipped = 0;
    for (int round = 0; round < 8; ++round) {
      const std::vector<double> v = patterned_values(rng, lines, S, inner);
      std::vector<double> fresh(v.size(), -1.0);
      block_stage_dense(P, lines, inner, v.data(), fresh.data());
      for (std::uint8_t f : flags) skipped += f;  // known zero before this round
      omp_set_num_threads(1 + round % 2);
      block_stage(P, shape, v.data(), target.data(), true, true);
      ASSERT_EQ(std::memcmp(fresh.data(), target.data(), v.size() * sizeof(double)), 0)
          << "inner " << inner << " round " << round;
    }
    omp_set_num_threads(omp_get_num_procs());
    EXPECT_GT(skipped, 0) << "inner " << inner << ": some zero job was known";
  }
}

// The stage by its definition, one entry at a time: each entry's chain over its row's terms in
// ascending column order, every multiply-add either fused (fma) or rounded twice (the kernel's
// build has FMA or not: its AVX2/AVX-512 clones fuse, the baseline one does not).
std::vector<double> stage_oracle(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner,
                                 const std::vector<double>& source, bool fused) {
  const std::int64_t S = P.outerSize();
  std::vector<double> target(static_cast<size_t>(lines * S * inner));
  for (std::int64_t o = 0; o < lines; ++o)
    for (std::int64_t s = 0; s < S; ++s)
      for (std::int64_t i = 0; i < inner; ++i) {
        double acc = 0.0;
        for (TransitionMatrix::InnerIterator it(P, s); it; ++it) {
          const double x = source[static_cast<size_t>((o * S + it.col()) * inner + i)];
          if (fused) {
            acc = std::fma(it.value(), x, acc);
          } else {
            volatile double product = it.value() * x;  // rounded on its own
            acc = acc + product;
          }
        }
        target[static_cast<size_t>((o * S + s) * inner + i)] = acc;
      }
  return target;
}

// Rows of very different lengths (so register blocks of rows have long tails), some empty, and
// rows that reach the last state (the vector loads must not read past the source: those rows
// go one by one).
TransitionMatrix uneven_rows(std::mt19937_64& rng, int S) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<Eigen::Triplet<double, std::int32_t>> entries;
  for (int s = 0; s < S; ++s) {
    if (s % 11 == 5) continue;  // empty
    const bool to_last = s % 7 == 3;
    const int half = 1 + static_cast<int>(uni(rng) * (s % 3 == 0 ? 12 : 3));
    const int centre = to_last ? S - 1 : static_cast<int>(uni(rng) * S);
    for (int c = std::max(0, centre - half); c <= std::min(S - 1, centre + half); ++c)
      if (uni(rng) < 0.9 || c == S - 1) entries.emplace_back(s, c, uni(rng) / (2 * half + 1));
  }
  TransitionMatrix P(S, S);
  P.setFromTriplets(entries.begin(), entries.end());
  P.makeCompressed();
  return P;
}

TEST(BlockStage, EveryPathIsTheDefinitionsChainBitForBit) {
  std::mt19937_64 rng(77);
  for (std::int64_t inner : {1, 2, 3, 4, 5, 6, 7, 8, 9, 16, 63, 64, 65, 130}) {
    for (int S : {1, 3, 9, 37}) {
      const TransitionMatrix P = uneven_rows(rng, S);
      for (std::int64_t lines : {1, 3}) {
        const std::vector<double> v = patterned_values(rng, lines, S, inner);
        const std::vector<double> fused = stage_oracle(P, lines, inner, v, true);
        const std::vector<double> rounded = stage_oracle(P, lines, inner, v, false);
        for (bool skip : {false, true})
          for (int threads : {1, 2}) {
            omp_set_num_threads(threads);
            std::vector<double> out(v.size(), -1.0);
            block_stage(P, whole_block_stage(P, lines, inner), v.data(), out.data(), threads > 1, skip);
            const size_t bytes = v.size() * sizeof(double);
            const bool same = std::memcmp(out.data(), fused.data(), bytes) == 0 ||
                              std::memcmp(out.data(), rounded.data(), bytes) == 0;
            EXPECT_TRUE(same) << "inner " << inner << ", S " << S << ", lines " << lines << ", skip " << skip
                              << ", threads " << threads;
          }
        omp_set_num_threads(omp_get_num_procs());
      }
    }
  }
}

// A random block-diagonal 2-block 4-D or 3-block 5-D model, as test_block_abstraction.cpp's.
struct Case {
  LinearModel model;
  Grid grid;
  Eigen::MatrixXd inputs;
};

Case block_case(std::mt19937_64& rng, const std::vector<std::vector<int>>& blocks, int n, int cells) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Case c;
  c.model.A = Eigen::MatrixXd::Zero(n, n);
  for (const auto& b : blocks)
    for (int i : b)
      for (int j : b) c.model.A(i, j) = i == j ? 0.5 + 0.4 * uni(rng) : 0.5 * uni(rng) - 0.25;
  c.model.offset = Eigen::VectorXd::Zero(n);
  c.model.noise_std = Eigen::VectorXd(n);
  c.grid.lower = Eigen::VectorXd::Constant(n, -2.0);
  c.grid.upper = Eigen::VectorXd::Constant(n, 2.0);
  c.grid.widths = Eigen::VectorXd::Constant(n, 4.0 / cells);
  c.grid.cells.assign(static_cast<size_t>(n), cells);
  for (int d = 0; d < n; ++d) c.model.noise_std(d) = c.grid.widths(d) * (0.3 + 2.0 * uni(rng));
  c.model.Bw = c.model.noise_std.asDiagonal();
  c.model.C = Eigen::MatrixXd::Identity(n, n);
  c.model.frame = Eigen::MatrixXd::Identity(n, n);
  c.model.B = Eigen::MatrixXd::Zero(n, 1);
  for (int d = 0; d < n; ++d) c.model.B(d, 0) = uni(rng) - 0.5;
  c.inputs = Eigen::MatrixXd(3, 1);
  c.inputs << -1.0, 0.0, 1.0;
  c.grid.strides.assign(static_cast<size_t>(n), 1);
  for (int d = n - 2; d >= 0; --d) c.grid.strides[static_cast<size_t>(d)] = c.grid.strides[static_cast<size_t>(d + 1)] * cells;
  c.grid.num_cells = c.grid.strides[0] * cells;
  c.grid.inside.assign(static_cast<size_t>(c.grid.num_cells), 1);
  for (auto& b : c.grid.inside) b = uni(rng) < 0.1 ? 0 : 1;
  return c;
}

// Values 0 outside the box |x_d| ≤ 1 of the first two coordinates and outside X, vector
// `dead` all zero.
std::vector<double> safe_set_values(std::mt19937_64& rng, const Case& c, int K, int dead) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<double> v(static_cast<size_t>(c.grid.num_cells * K), 0.0);
  for (std::int64_t x = 0; x < c.grid.num_cells; ++x) {
    const Eigen::VectorXd centre = c.grid.center(x);
    const bool live = c.grid.inside[static_cast<size_t>(x)] && std::abs(centre(0)) <= 1.0 && std::abs(centre(1)) <= 1.0;
    for (int k = 0; k < K; ++k)
      if (live && k != dead) v[static_cast<size_t>(x * K + k)] = uni(rng) < 0.2 ? 1.0 : uni(rng);
  }
  return v;
}

TEST(BlockKernel, SkippingZerosIsTheReferenceKernelBitForBit) {
  std::mt19937_64 rng(8);
  const std::vector<std::vector<std::vector<int>>> shapes = {{{0, 2}, {1, 3}}, {{0, 3}, {1}, {2, 4}}};
  for (int trial = 0; trial < 4; ++trial) {
    const auto& blocks = shapes[static_cast<size_t>(trial % 2)];
    const Case c = block_case(rng, blocks, trial % 2 ? 5 : 4, trial % 2 ? 5 : 7);
    BlockAbstraction fast = build_block_abstraction(c.model, c.grid, c.inputs, 1e-6, std::int64_t{1} << 32);
    BlockAbstraction reference = fast;
    reference.skip_zeros = false;
    fast.parallel_threshold = 0;  // every stage threaded
    const int K = 3;
    std::vector<double> v = safe_set_values(rng, c, K, trial % K);
    std::vector<double> out(v.size()), ref(v.size()), scratch(v.size());
    for (int round = 0; round < 3; ++round) {
      for (int u = 0; u < fast.num_inputs(); ++u) {
        omp_set_num_threads(1 + (u + round) % 2);
        // unchanged: v is the same as at the previous call from the round's second input on.
        fast.expectation(u, v.data(), K, out.data(), scratch.data(), 0, u > 0);
        reference.expectation(u, v.data(), K, ref.data(), scratch.data());
        ASSERT_EQ(std::memcmp(out.data(), ref.data(), out.size() * sizeof(double)), 0)
            << "trial " << trial << " round " << round << " u " << u;
      }
      // In place: a zero vector comes alive, a live one dies (the lanes change).
      for (std::int64_t x = 0; x < c.grid.num_cells; ++x) {
        v[static_cast<size_t>(x * K + (trial + round + 1) % K)] = 0.0;
        if (c.grid.inside[static_cast<size_t>(x)]) v[static_cast<size_t>(x * K + (trial + round) % K)] = 0.25;
      }
    }
    omp_set_num_threads(omp_get_num_procs());
    EXPECT_LT(fast.multiply_adds_done(), reference.multiply_adds_done()) << "trial " << trial;
    EXPECT_EQ(reference.multiply_adds_done(), 3 * fast.sweep_multiply_adds(K))
        << "the reference does every term of the structure's count, three sweeps";
  }
}

TEST(BlockEstimate, LiveCellsScaleTheWorkAndAllLiveIsTheStructuresCount) {
  std::mt19937_64 rng(21);
  const Case c = block_case(rng, {{0, 2}, {1, 3}}, 4, 7);
  const int K = 3;
  std::vector<std::uint8_t> all(static_cast<size_t>(c.grid.num_cells), 1), box(all.size(), 0), none(all.size(), 0);
  for (std::int64_t x = 0; x < c.grid.num_cells; ++x)
    box[static_cast<size_t>(x)] = std::abs(c.grid.center(x)(0)) <= 1.0 && std::abs(c.grid.center(x)(1)) <= 1.0;
  const BlockEstimate plain = estimate_block_abstraction(c.model, c.grid, c.inputs, 1e-6, K);
  const BlockEstimate every = estimate_block_abstraction(c.model, c.grid, c.inputs, 1e-6, K, &all);
  const BlockEstimate some = estimate_block_abstraction(c.model, c.grid, c.inputs, 1e-6, K, &box);
  const BlockEstimate dead = estimate_block_abstraction(c.model, c.grid, c.inputs, 1e-6, K, &none);
  EXPECT_EQ(plain.expected_work, plain.work);
  EXPECT_TRUE(plain.live_fraction.empty());
  EXPECT_DOUBLE_EQ(every.expected_work, every.work);
  ASSERT_EQ(some.live_fraction.size(), 2u);
  // |centre| ≤ 1 holds for 3 of the 7 cells per axis: stage 0 keeps the range of x1's 3 values
  // (3/7 of block 0's states), stage 1 the 3 of 7 lines live × 3/7 of each line (9/49).
  EXPECT_NEAR(some.live_fraction[0], 3.0 / 7.0, 1e-12);
  EXPECT_NEAR(some.live_fraction[1], 9.0 / 49.0, 1e-12);
  EXPECT_LT(some.expected_work, 0.7 * some.work);
  EXPECT_EQ(dead.expected_work, 0.0);
  // And the kernel on values live in that box does less than the structure's count.
  BlockAbstraction s = build_block_abstraction(c.model, c.grid, c.inputs, 1e-6, std::int64_t{1} << 32);
  std::vector<double> v = safe_set_values(rng, c, K, -1), out(v.size()), scratch(v.size());
  for (int u = 0; u < s.num_inputs(); ++u) s.expectation(u, v.data(), K, out.data(), scratch.data());
  std::printf("estimate %.4g (structure %.4g), done in one sweep %.4g\n", some.expected_work, some.work,
              s.multiply_adds_done());
  EXPECT_LT(s.multiply_adds_done(), s.sweep_multiply_adds(K));
}

// 4-D, blocks {x1, x3} {x2, x4} (test_block_synthesis.cpp's problem, two layers).
std::string problem_4d(const std::string& formula) {
  return R"(name = "blocks4d"
[model]
A = [[0.80, 0.0, 0.15, 0.0], [0.0, 0.75, 0.0, -0.1], [0.3, 0.0, 0.6, 0.0], [0.0, 0.2, 0.0, 0.7]]
B = [[0.5], [0.4], [0.0], [0.1]]
C = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
Bw = [[0.45, 0.0, 0.0, 0.0], [0.0, 0.4, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 0.0, 0.6]]
offset = [0.05, 0.0, 0.0, -0.05]
[state_space]
lower = [-2.0, -2.0, -2.0, -2.0]
upper = [2.0, 2.0, 2.0, 2.0]
cells = [8, 7, 5, 6]
[inputs]
lower = [-1.0]
upper = [1.0]
points = [3]
[abstraction]
tolerance = 1e-9
method = "block"
[spec]
formula = ")" + formula + R"("
[spec.regions.a]
lower = [0.5, -1.0]
upper = [2.0, 1.0]
[spec.regions.b]
lower = [-1.0, 1.0]
upper = [0.0, 2.0]
[spec.regions.c]
lower = [-2.0, -2.0]
upper = [-0.5, -0.5]
[[layers]]
epsilon = 0.5
[[layers]]
epsilon = 0.3
[similarity]
D = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
delta = [[0.0, 0.04], [0.0, 0.01]]
)";
}

TEST(BlockSynthesis, SkippingZerosGivesTheSameDpBitForBit) {
  for (const char* formula : {"!b U a", "F a & F c", "G[0,3] !b"}) {
    const Synthesis s = synthesize(parse_problem(problem_4d(formula), "block.toml"));
    ASSERT_EQ(s.choice.method, AbstractionMethod::block);
    Synthesis fast = s, reference = s;  // copies: fresh work arrays, the count so far
    std::get<BlockAbstraction>(reference.abstraction).skip_zeros = false;
    const double before = s.block().multiply_adds_done();
    const RobustDpResult a = solve_robust_dp(fast, s.layers, RobustDpSettings{});
    const RobustDpResult b = solve_robust_dp(reference, s.layers, RobustDpSettings{});
    ASSERT_EQ(a.value.size(), b.value.size());
    ASSERT_EQ(std::memcmp(a.value.data(), b.value.data(), a.value.size() * sizeof(double)), 0) << formula;
    EXPECT_EQ(a.input, b.input) << formula;
    EXPECT_EQ(a.sweeps(), b.sweeps()) << formula;
    const double skipping = fast.block().multiply_adds_done() - before, every = reference.block().multiply_adds_done() - before;
    EXPECT_GT(skipping, 0.0) << formula;
    EXPECT_LT(skipping, every) << formula;
    EXPECT_GT(s.block().multiply_adds_done(), 0.0) << formula << ": the count survives the copies of the synthesis";
    std::printf("%s: %lld sweeps, multiply-adds %.4g (zeros skipped) vs %.4g\n", formula,
                static_cast<long long>(a.sweeps()), skipping, every);
  }
}

}  // namespace
}  // namespace mlsr
