// The block mode in the whole synthesis (docs/abstraction-modes.md, "block"):
//  - against the exact mode on small block-diagonal problems (2 blocks of 2-D; 3 blocks of
//    2, 1 and 2 coordinates; two layers; three DFAs): the block DP's values (tolerance
//    1e-12) are never above the untruncated exact mode's certified upper bound and within
//    1e-9 of its values (the two differ by rounding, their slacks and truncation only);
//  - on a diagonal problem, block = separable;
//  - the problem file forces ("block") or forbids (auto_block = false) it; the policy file
//    records the method and the blocks; the DP memory check counts its work arrays.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "common/abstraction/abstraction_choice.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

const char* kFormulas[] = {"!b U a", "F a & F c", "G[0,3] !b"};

// 4-D: zones (x1, x2) each coupled with its own slow coordinate (x3, x4), as bas4d.
std::string two_blocks_4d(const std::string& method, const std::string& formula) {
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
tolerance = 1e-12
method = ")" + method + R"("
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

// 5-D: blocks {x1, x4}, {x2}, {x3, x5}.
std::string three_blocks_5d(const std::string& method, const std::string& formula) {
  return R"(name = "blocks5d"
[model]
A = [[0.8, 0.0, 0.0, 0.2, 0.0], [0.0, 0.7, 0.0, 0.0, 0.0], [0.0, 0.0, 0.75, 0.0, 0.15],
     [-0.2, 0.0, 0.0, 0.6, 0.0], [0.0, 0.0, 0.25, 0.0, 0.5]]
B = [[0.5, 0.0], [0.0, 0.4], [0.3, 0.0], [0.0, 0.0], [0.0, 0.2]]
C = [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]]
Bw = [[0.5, 0.0, 0.0, 0.0, 0.0], [0.0, 0.45, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0, 0.0],
      [0.0, 0.0, 0.0, 0.6, 0.0], [0.0, 0.0, 0.0, 0.0, 0.7]]
[state_space]
lower = [-2.0, -2.0, -2.0, -2.0, -2.0]
upper = [2.0, 2.0, 2.0, 2.0, 2.0]
cells = [6, 5, 5, 4, 4]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [2, 2]
[abstraction]
tolerance = 1e-12
method = ")" + method + R"("
[spec]
formula = ")" + formula + R"("
[spec.regions.a]
lower = [0.5, -1.0, -2.0]
upper = [2.0, 1.0, 2.0]
[spec.regions.b]
lower = [-1.0, 1.0, -2.0]
upper = [0.0, 2.0, 0.0]
[spec.regions.c]
lower = [-2.0, -2.0, -2.0]
upper = [-0.5, -0.5, 2.0]
[[layers]]
epsilon = 0.5
[[layers]]
epsilon = 0.3
[similarity]
D = [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0, 0.0],
     [0.0, 0.0, 0.0, 0.0, 1.0]]
delta = [[0.0, 0.04], [0.0, 0.01]]
)";
}

// The exact mode untruncated (tolerance 0: every mass kept) is the reference: its certified
// upper bound is ≥ the optimal value on the untruncated abstraction, which the block mode's
// truncated (1e-12) values may not exceed.
void expect_block_matches_exact(const std::string& block_text, std::string exact_text, const std::string& context) {
  const std::string key = "tolerance = 1e-12";
  ASSERT_NE(exact_text.find(key), std::string::npos);
  exact_text.replace(exact_text.find(key), key.size(), "tolerance = 0.0");
  const Synthesis block = synthesize(parse_problem(block_text, "block.toml"));
  const Synthesis exact = synthesize(parse_problem(exact_text, "exact.toml"));
  ASSERT_EQ(block.choice.method, AbstractionMethod::block) << context;
  ASSERT_EQ(exact.choice.method, AbstractionMethod::exact) << context;
  ASSERT_EQ(block.dp.value.size(), exact.dp.value.size());
  ASSERT_TRUE(exact.dp.upper_certified) << context;
  double worst = 0.0, largest = 0.0, above = -1.0;
  for (size_t k = 0; k < exact.dp.value.size(); ++k) {
    worst = std::max(worst, std::abs(exact.dp.value[k] - block.dp.value[k]));
    largest = std::max(largest, exact.dp.value[k] * (exact.dp.input[k] >= 0));
    if (exact.dp.input[k] >= 0) above = std::max(above, block.dp.value[k] - exact.dp.upper_value[k]);
  }
  EXPECT_LE(above, 1e-12) << context << ": a block value above the exact mode's certified upper bound";
  EXPECT_LE(worst, 1e-9) << context;
  EXPECT_GT(largest, 0.3) << context << ": the comparison must not be vacuous";
  EXPECT_LE(block.max_truncation_bound, 1e-9) << context;
  EXPECT_GT(block.stored_entries, 0);
  std::printf("%s: %zu slots, max |block − exact| = %.3g, largest %.4f, sweeps %lld / %lld\n", context.c_str(),
              exact.dp.value.size(), worst, largest, static_cast<long long>(block.dp.sweeps()),
              static_cast<long long>(exact.dp.sweeps()));
}

TEST(BlockSynthesis, TwoBlocksOf2DEqualTheExactMode) {
  for (const char* f : kFormulas)
    expect_block_matches_exact(two_blocks_4d("block", f), two_blocks_4d("exact", f), std::string("4-D ") + f);
}

TEST(BlockSynthesis, ThreeBlocksOfMixedSizeEqualTheExactMode) {
  for (const char* f : kFormulas)
    expect_block_matches_exact(three_blocks_5d("block", f), three_blocks_5d("exact", f), std::string("5-D ") + f);
}

TEST(BlockSynthesis, OnADiagonalProblemBlockEqualsSeparable) {
  std::string text = three_blocks_5d("block", "!b U a");
  // Every off-diagonal entry of A removed: five 1-D blocks.
  const std::string A = "A = [[0.8, 0.0, 0.0, 0.2, 0.0], [0.0, 0.7, 0.0, 0.0, 0.0], [0.0, 0.0, 0.75, 0.0, 0.15],\n"
                        "     [-0.2, 0.0, 0.0, 0.6, 0.0], [0.0, 0.0, 0.25, 0.0, 0.5]]";
  const std::string diagonal = "A = [[0.8, 0.0, 0.0, 0.0, 0.0], [0.0, 0.7, 0.0, 0.0, 0.0], [0.0, 0.0, 0.75, 0.0, 0.0],\n"
                               "     [0.0, 0.0, 0.0, 0.6, 0.0], [0.0, 0.0, 0.0, 0.0, 0.5]]";
  ASSERT_NE(text.find(A), std::string::npos);
  text.replace(text.find(A), A.size(), diagonal);
  std::string separable_text = text;
  separable_text.replace(separable_text.find("method = \"block\""), 16, "method = \"separable\"");
  const Synthesis block = synthesize(parse_problem(text, "block.toml"));
  const Synthesis separable = synthesize(parse_problem(separable_text, "separable.toml"));
  ASSERT_EQ(block.choice.method, AbstractionMethod::block);
  ASSERT_EQ(separable.choice.method, AbstractionMethod::separable);
  EXPECT_EQ(block.block().num_blocks(), 5);
  double worst = 0.0, largest = 0.0;
  for (size_t k = 0; k < block.dp.value.size(); ++k) {
    worst = std::max(worst, std::abs(block.dp.value[k] - separable.dp.value[k]));
    largest = std::max(largest, block.dp.value[k]);
  }
  EXPECT_LE(worst, 1e-9);
  EXPECT_GT(largest, 0.3);
  EXPECT_EQ(block.dp.iterations, separable.dp.iterations);
}

// The progress optimisation (synth/dp/progress_policy.hpp) runs on the block mode's own kernel:
// on the 4-D two-block problem its choices, expected steps and re-evaluated bound are those of
// the exact mode (within the two kernels' rounding), and it is applied (before, block mode fell
// through to the exact mode's empty abstraction).
TEST(BlockSynthesis, ProgressOptimisationRunsOnTheBlockKernel) {
  auto with_slack = [](std::string text) {
    text.replace(text.find("[spec]"), 6, "[synthesis]\nprogress_slack = 1e-6\n[spec]");
    return text;
  };
  const Synthesis block = synthesize(parse_problem(with_slack(two_blocks_4d("block", "!b U a")), "block.toml"));
  const Synthesis exact = synthesize(parse_problem(with_slack(two_blocks_4d("exact", "!b U a")), "exact.toml"));
  ASSERT_EQ(block.choice.method, AbstractionMethod::block);
  ASSERT_TRUE(block.progress.applied);
  ASSERT_TRUE(exact.progress.applied);
  ASSERT_TRUE(block.dp.upper_certified);
  ASSERT_EQ(block.progress.expected_steps.size(), exact.progress.expected_steps.size());
  double worst_value = 0.0, worst_steps = 0.0, largest_steps = 0.0;
  for (size_t k = 0; k < block.dp.value.size(); ++k) {
    worst_value = std::max(worst_value, std::abs(block.dp.value[k] - exact.dp.value[k]));
    // The re-evaluation runs closer to its fixed point than the bound's DP, so it may pass the
    // bound's iterate; never the interval check's certified upper bound of the optimum.
    if (block.dp.input[k] >= 0) {
      EXPECT_LE(block.dp.value[k], block.dp.upper_value[k] + 1e-12) << "slot " << k << ": above the optimum";
    }
  }
  for (size_t k = 0; k < block.progress.expected_steps.size(); ++k) {
    const double b = block.progress.expected_steps[k], e = exact.progress.expected_steps[k];
    if (!std::isfinite(b) || !std::isfinite(e)) {
      EXPECT_EQ(std::isfinite(b), std::isfinite(e)) << "slot " << k;
      continue;
    }
    worst_steps = std::max(worst_steps, std::abs(b - e));
    largest_steps = std::max(largest_steps, b);
  }
  EXPECT_LE(worst_value, 1e-8);
  EXPECT_LE(worst_steps, 1e-6 * std::max(1.0, largest_steps));
  EXPECT_GT(largest_steps, 1.0) << "the comparison must not be vacuous";
}

TEST(BlockSynthesis, OneBlockIsABadInputThatNamesExact) {
  std::string text = two_blocks_4d("block", "!b U a");
  const std::string row = "[0.0, 0.75, 0.0, -0.1]";
  text.replace(text.find(row), row.size(), "[0.1, 0.75, 0.0, -0.1]");  // x2 depends on x1: one block
  try {
    synthesize(parse_problem(text, "one_block.toml"));
    FAIL() << "one block must be refused";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("one_block.toml"), std::string::npos) << what;
    EXPECT_NE(what.find("one block {x1, x2, x3, x4}"), std::string::npos) << what;
    EXPECT_NE(what.find("use \"exact\""), std::string::npos) << what;
  }
}

TEST(BlockSynthesis, ProblemFileForcesOrForbidsAndPolicyFileRecords) {
  const Problem forced = parse_problem(two_blocks_4d("block", "!b U a"), "b.toml");
  EXPECT_EQ(forced.abstraction_method, AbstractionMethod::block);
  EXPECT_TRUE(forced.auto_block);
  std::string text = two_blocks_4d("auto", "!b U a");
  text.replace(text.find("method = \"auto\""), 15, "method = \"auto\"\nauto_block = false");
  const Problem forbidden = parse_problem(text, "f.toml");
  EXPECT_FALSE(forbidden.auto_block);
  const LinearModel model = make_linear_model(forbidden.model);
  const Grid grid = make_grid(forbidden, model);
  const AbstractionChoice c = problem_abstraction_choice(forbidden, model, grid, problem_dfa(forbidden));
  EXPECT_NE(c.method, AbstractionMethod::block) << c.reason;
  EXPECT_TRUE(c.block_applies);
  EXPECT_NE(c.reason.find("auto_block = false"), std::string::npos) << c.reason;
  EXPECT_EQ(c.blocks, "{x1, x3} {x2, x4}");
  // A wrong value names the key and what is accepted.
  std::string bad = two_blocks_4d("auto", "!b U a");
  bad.replace(bad.find("method = \"auto\""), 15, "method = \"auto\"\nauto_block = \"no\"");
  try {
    parse_problem(bad, "bad.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("abstraction.auto_block"), std::string::npos) << e.what();
  }
  try {
    parse_problem(std::string(two_blocks_4d("blocks", "!b U a")), "bad.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("\"block\""), std::string::npos) << e.what();
  }

  const std::string dir = test::make_temp_dir("block_policy");
  const Synthesis s = synthesize(forced);
  write_policy_file(dir + "/p.h5", make_policy_table(s));
  const PolicyTable t = read_policy_file(dir + "/p.h5");
  EXPECT_EQ(t.abstraction_method, "block");
  EXPECT_EQ(t.abstraction_blocks, "{x1, x3} {x2, x4}");
  EXPECT_GT(t.max_truncation_bound, 0.0);
}

TEST(BlockSynthesis, DpMemoryCountsTheWorkArrays) {
  Synthesis s = synthesize(parse_problem(two_blocks_4d("block", "!b U a"), "b.toml"));
  const DpMemoryInput before = dp_memory_input(s, 2, SynthesisOptions{}, false);
  const DpMemoryInput after = dp_memory_input(s, 2, SynthesisOptions{}, true);
  const int LA = 2 * s.dfa.num_active();
  EXPECT_EQ(after.block_work_bytes, s.block().work_bytes(LA));
  EXPECT_GE(before.block_work_bytes, after.block_work_bytes);
  EXPECT_GE(after.block_work_bytes, 3 * s.grid.num_cells * LA * static_cast<std::int64_t>(sizeof(double)));
  EXPECT_EQ(after.abstraction_bytes, s.block().bytes());
  EXPECT_GE(dp_memory(after).stage_cache, static_cast<double>(after.block_work_bytes));
}

}  // namespace
}  // namespace mlsr
