// [layers_auto] under mpirun (issue #36; docs/distributed.md): rank 0 runs the layer search
// alone, in one process, the others wait; then every rank synthesises the written problem
// (tuned_problem_text, recorded as the policy file's /@problem) distributed. Checked on the
// 1-D car park with a one-layer search whose budget (60 s) is far from what it takes (~0.3 s),
// so that the wall clock decides nothing:
// - the file under `mpirun -np 2` is bit for bit that of `mlsr synth` in one process of the
//   problem it records (the chosen layers' explicit problem), and that of the one-process
//   `mlsr synth` of the [layers_auto] file but for the problem text's header comment, which
//   names the search's seconds (the rest of the text, the chosen problem, is the same);
// - an error of the search on rank 0 (a budget too small) ends every rank: exit 1, the message
//   once, from process 0, no file;
// - with --checkpoint, killed in the final synthesis's value iteration, the rerun searches again
//   and resumes the final's DP from the ranks' parts: the same file.
//
// Skipped (GTEST_SKIP, with the reason) only in a build without MPI.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "support/mpirun_mlsr.hpp"
#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;
using mlsr::test::make_temp_dir;
using mlsr::test::mpirun_mlsr;
using mlsr::test::read_file;
using mlsr::test::run_command;
using mlsr::test::same_policy;
using mlsr::test::source_path;
using mlsr::test::write_file;

// The policy file's /@problem, the text of the problem it was synthesised from, into `path`.
void write_recorded_problem(const std::string& policy, const std::string& path) {
  const auto r = run_command(
      "/usr/bin/python3 -c \"import h5py, sys; t = h5py.File(sys.argv[1], 'r').attrs['problem']; "
      "open(sys.argv[2], 'wb').write(t.encode() if isinstance(t, str) else t)\" '" +
      policy + "' '" + path + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

// A text without its leading comment lines (the written problem's header names the search's seconds).
std::string body(const std::string& text) {
  size_t at = 0;
  while (at < text.size() && (text[at] == '#' || text[at] == '\n')) {
    const size_t end = text.find('\n', at);
    if (end == std::string::npos) return "";
    at = end + 1;
  }
  return text.substr(at);
}

class DistributedLayersAuto : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!mlsr::test::have_mpirun) return;
    dir_ = make_temp_dir("mpi_layers_auto");
    std::string text = read_file(source_path("experiments/carpark1d_auto.toml"));
    const std::string count = "count = 2";
    if (text.find(count) != std::string::npos) text.replace(text.find(count), count.size(), "count = 1");
    problem_ = dir_ + "/carpark1d_auto.toml";
    write_file(problem_, text);
    const auto one = mpirun_mlsr(0, "synth '" + problem_ + "' -o '" + dir_ + "/one.h5'");
    ready_ = one.exit_code == 0 && text.find("count = 1") != std::string::npos;
    setup_errors_ = one.err;
  }
  static void TearDownTestSuite() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  void SetUp() override {
    if (!mlsr::test::have_mpirun) GTEST_SKIP() << "built without MPI: [layers_auto] under mpirun is not tested";
    ASSERT_TRUE(ready_) << setup_errors_;
  }
  // `file` is `mlsr synth` in one process of the problem it records, bit for bit.
  static void expect_the_recorded_problems_file(const std::string& file) {
    const std::string chosen = file + ".chosen.toml", again = file + ".again.h5";
    write_recorded_problem(file, chosen);
    const std::string text = read_file(chosen);
    EXPECT_EQ(body(text).find("[layers_auto]"), std::string::npos) << text;
    EXPECT_NE(text.find("[[layers]]"), std::string::npos) << text;
    const auto r = mpirun_mlsr(0, "synth '" + chosen + "' -o '" + again + "'");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::string why;
    EXPECT_TRUE(same_policy(again, file, &why)) << why;
  }
  static std::string dir_, problem_, setup_errors_;
  static bool ready_;
};

std::string DistributedLayersAuto::dir_, DistributedLayersAuto::problem_, DistributedLayersAuto::setup_errors_;
bool DistributedLayersAuto::ready_ = false;

}  // namespace

TEST_F(DistributedLayersAuto, RankZeroSearchesAndEveryRankSynthesisesTheChosenProblem) {
  const std::string two = dir_ + "/two.h5";
  const auto r = mpirun_mlsr(2, "synth '" + problem_ + "' -o '" + two + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string chose = "[layers_auto] chose 1 layer(s)";
  ASSERT_NE(r.err.find(chose), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(chose, r.err.find(chose) + 1), std::string::npos) << "one search, on rank 0:\n" << r.err;
  EXPECT_NE(r.err.find("the chosen layers' synthesis, distributed over 2 processes"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("halo exchange"), std::string::npos) << "the final synthesis is distributed:\n" << r.err;
  expect_the_recorded_problems_file(two);
  // The one-process run of the [layers_auto] file chose the same problem and wrote the same
  // file but for the recorded text's header (the search's seconds).
  const std::string a = dir_ + "/one.toml.rec", b = dir_ + "/two.toml.rec";
  write_recorded_problem(dir_ + "/one.h5", a);
  write_recorded_problem(two, b);
  EXPECT_EQ(body(read_file(a)), body(read_file(b)));
  std::string why;
  EXPECT_FALSE(same_policy(dir_ + "/one.h5", two, &why));
  EXPECT_NE(why.find("1 difference(s): differs: attribute /@problem"), std::string::npos) << why;
}

TEST_F(DistributedLayersAuto, AnErrorOfTheSearchOnRankZeroEndsEveryRank) {
  std::string text = read_file(problem_);
  const std::string budget = "budget_seconds = 60";
  ASSERT_NE(text.find(budget), std::string::npos);
  text.replace(text.find(budget), budget.size(), "budget_seconds = 0.000001");
  const std::string problem = dir_ + "/no_budget.toml", out = dir_ + "/no_budget.h5";
  write_file(problem, text);
  const auto r = mpirun_mlsr(2, "synth '" + problem + "' -o '" + out + "'");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  const std::string needle = "mlsr (process 0 of 2): " + problem + ": key 'layers_auto.budget_seconds'";
  const auto first = r.err.find(needle);
  ASSERT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(needle, first + 1), std::string::npos) << "printed more than once:\n" << r.err;
  EXPECT_EQ(r.err.find("mlsr (process 1 of 2)"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(DistributedLayersAuto, KilledInTheFinalSynthesisSearchesAgainAndResumes) {
  const std::string out = dir_ + "/resumed.h5", checkpoints = dir_ + "/ck";
  const std::string args = "synth '" + problem_ + "' -o '" + out + "' --checkpoint '" + checkpoints + "' --checkpoint-every 0";
  const auto killed = mpirun_mlsr(2, args, "value_iteration:10");
  EXPECT_NE(killed.exit_code, 0) << "the stop point was not reached: " << killed.err;
  EXPECT_FALSE(fs::exists(out));
  ASSERT_TRUE(fs::exists(checkpoints + "/dp_state.rank0.h5") && fs::exists(checkpoints + "/dp_state.rank1.h5"))
      << "the search's own DPs write no checkpoint, the distributed final one part per rank: " << killed.err;
  ASSERT_FALSE(fs::exists(checkpoints + "/dp_state.h5"));
  const auto resumed = mpirun_mlsr(2, args);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("[layers_auto] chose"), std::string::npos) << "the search restarts:\n" << resumed.err;
  EXPECT_NE(resumed.err.find("resuming from sweep"), std::string::npos) << resumed.err;
  EXPECT_FALSE(fs::exists(checkpoints));
  expect_the_recorded_problems_file(out);
}
