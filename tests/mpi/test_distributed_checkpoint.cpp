// Checkpoints under mpirun (issue #36; docs/checkpoint.md): each rank writes its slab's part
// (DIR/dp_state.rank<R>.h5). A run of `mpirun -np 2 mlsr synth --checkpoint DIR` killed at a
// point of the DP (MLSR_TEST_STOP_AT, every rank at the same sweep) and run again resumes and
// writes the uninterrupted run's policy file bit for bit, which is also the one-process run's
// (scripts/policy_diff.py: everything but the timings): the 1-D car park inside a policy step,
// late in value iteration and in the interval check; the 4-D car park of
// tests/slow/test_kill_4d.cpp and its 2-D strip in the abstraction, early in value iteration,
// in a policy step and in the interval check. SIGTERM: every rank writes its part, exit 1, no policy file. A resume with another number of processes, in one process, or from
// parts of different sweeps is refused with exit 1 naming why, and leaves DIR as it was.
//
// Skipped (GTEST_SKIP, with the reason) only in a build without MPI.
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/car_park_strip_problem.hpp"
#include "support/mpirun_mlsr.hpp"
#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;
using mlsr::test::make_temp_dir;
using mlsr::test::same_policy;
using mlsr::test::read_file;
using mlsr::test::source_path;
using mlsr::test::write_file;

constexpr bool have_mpi = mlsr::test::have_mpirun;

#define SKIP_WITHOUT_MPI() \
  if (!have_mpi) GTEST_SKIP() << "built without MPI: the distributed checkpoints are not tested"

// `mpirun -np 2 mlsr synth problem --checkpoint DIR` killed at `stop` (SIGKILL on every rank),
// then the same command: each of `references` (uninterrupted runs' files) bit for bit, and the
// folder removed. `resumes`: the kill came after a checkpoint (a DP point), so the rerun says it
// resumes; else (the abstraction) the killed run left no part and the rerun starts afresh.
void expect_killed_run_resumes(const std::string& problem, const std::string& dir, const std::string& stop,
                               const std::vector<std::string>& references, bool resumes = true) {
  const std::string tag = stop.substr(0, stop.find(':'));
  const std::string checkpoints = dir + "/ck_" + tag, out = dir + "/resumed_" + tag + ".h5";
  const std::string args = "synth '" + problem + "' -o '" + out + "' --checkpoint '" + checkpoints + "' --checkpoint-every 0";
  const auto killed = mlsr::test::mpirun_mlsr(2, args, stop);
  EXPECT_NE(killed.exit_code, 0) << stop << " was not reached: " << killed.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(fs::exists(checkpoints + "/dp_state.rank0.h5") && fs::exists(checkpoints + "/dp_state.rank1.h5"), resumes)
      << stop << ": each rank keeps its part";
  const auto resumed = mlsr::test::mpirun_mlsr(2, args);
  ASSERT_EQ(resumed.exit_code, 0) << stop << ": " << resumed.err;
  EXPECT_EQ(resumed.err.find("resuming from sweep") != std::string::npos, resumes) << resumed.err;
  std::string why;
  for (const std::string& reference : references)
    EXPECT_TRUE(same_policy(reference, out, &why)) << stop << " against " << reference << ": " << why;
  EXPECT_FALSE(fs::exists(checkpoints)) << "the folder is removed after the policy file is written";
}

// The 1-D car park (200 cells: value iteration with five policy steps, an eight-sweep interval
// check) without the progress optimisation, which a distributed run does not apply.
std::string car_park(const std::string& dir) {
  std::string text = read_file(source_path("experiments/carpark1d.toml"));
  const auto at = text.find("\n[synthesis]\n");
  if (at == std::string::npos) text += "\n[synthesis]\nprogress_slack = 0\n";
  else text.insert(at + 13, "progress_slack = 0\n");
  const std::string path = dir + "/carpark1d.toml";
  write_file(path, text);
  return path;
}

// The problem and its uninterrupted policy files in one process and under -np 2, made once
// for the suite (each mpirun costs ~1 s of start-up).
class DistributedCheckpoint : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!have_mpi) return;
    dir_ = make_temp_dir("mpi_checkpoint");
    problem_ = car_park(dir_);
    const auto a = mlsr::test::mpirun_mlsr(0, "synth '" + problem_ + "' -o '" + dir_ + "/one.h5'");
    const auto b = mlsr::test::mpirun_mlsr(2, "synth '" + problem_ + "' -o '" + dir_ + "/two.h5'");
    ready_ = a.exit_code == 0 && b.exit_code == 0;
    setup_errors_ = a.err + b.err;
  }
  static void TearDownTestSuite() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  void SetUp() override {
    SKIP_WITHOUT_MPI();
    ASSERT_TRUE(ready_) << setup_errors_;
  }
  static std::string args(const std::string& out, const std::string& checkpoints, const std::string& every) {
    return "synth '" + problem_ + "' -o '" + out + "' --checkpoint '" + checkpoints + "' --checkpoint-every " + every;
  }
  void expect_resumes_bit_for_bit(const std::string& stop) {
    expect_killed_run_resumes(problem_, dir_, stop, {dir_ + "/two.h5", dir_ + "/one.h5"});
  }
  static std::string dir_, problem_, setup_errors_;
  static bool ready_;
};

std::string DistributedCheckpoint::dir_, DistributedCheckpoint::problem_, DistributedCheckpoint::setup_errors_;
bool DistributedCheckpoint::ready_ = false;

}  // namespace

// Inside a policy step (value iteration's 14th sweep is the last checkpoint before it), in
// value iteration after the policy steps (its 18th of 20 plain sweeps), and in the interval
// check (the last checkpoint: the end of value iteration). The car park has no phase 2 (the
// interval check certifies it) and a distributed run no progress optimisation.
TEST_F(DistributedCheckpoint, KilledInAPolicyStepResumesBitForBit) { expect_resumes_bit_for_bit("policy_step:5"); }
TEST_F(DistributedCheckpoint, KilledLateInValueIterationResumesBitForBit) {
  expect_resumes_bit_for_bit("value_iteration:18");
}
TEST_F(DistributedCheckpoint, KilledInTheIntervalCheckResumesBitForBit) { expect_resumes_bit_for_bit("upper_check:2"); }

TEST_F(DistributedCheckpoint, SigtermCheckpointsEveryRankAndOtherProcessCountsAreRefused) {
  const std::string checkpoints = dir_ + "/ck_term", out = dir_ + "/resumed_term.h5";
  // A long interval: the parts are the ones the stop writes. Each rank raises SIGTERM on itself.
  const auto stopped = mlsr::test::mpirun_mlsr(2, args(out, checkpoints, "3600"), "value_iteration:6:TERM");
  EXPECT_EQ(stopped.exit_code, 1) << stopped.err;
  EXPECT_NE(stopped.err.find("stopped by a signal"), std::string::npos) << stopped.err;
  EXPECT_FALSE(fs::exists(out));
  const std::string part0 = checkpoints + "/dp_state.rank0.h5", part1 = checkpoints + "/dp_state.rank1.h5";
  ASSERT_TRUE(fs::exists(part0) && fs::exists(part1)) << stopped.err;
  const std::string before0 = read_file(part0), before1 = read_file(part1);

  const auto three = mlsr::test::mpirun_mlsr(3, args(out, checkpoints, "3600"));
  EXPECT_EQ(three.exit_code, 1) << three.err;
  EXPECT_NE(three.err.find("processes=2, this run processes=3"), std::string::npos) << three.err;
  const auto one = mlsr::test::mpirun_mlsr(0, args(out, checkpoints, "3600"));
  EXPECT_EQ(one.exit_code, 1) << one.err;
  EXPECT_NE(one.err.find("the checkpoint of a run under mpirun"), std::string::npos) << one.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(read_file(part0), before0);
  EXPECT_EQ(read_file(part1), before1);

  // Rank 1's part of another sweep (a copy of a run stopped at sweep 3): refused as well.
  const std::string other = dir_ + "/ck_term3";
  ASSERT_EQ(mlsr::test::mpirun_mlsr(2, args(out, other, "3600"), "value_iteration:3:TERM").exit_code, 1);
  const std::string saved1 = dir_ + "/rank1_of_sweep6.h5";
  fs::copy_file(part1, saved1);
  fs::copy_file(other + "/dp_state.rank1.h5", part1, fs::copy_options::overwrite_existing);
  const auto mixed = mlsr::test::mpirun_mlsr(2, args(out, checkpoints, "3600"));
  EXPECT_EQ(mixed.exit_code, 1) << mixed.err;
  EXPECT_NE(mixed.err.find("its processes' parts disagree"), std::string::npos) << mixed.err;
  fs::copy_file(saved1, part1, fs::copy_options::overwrite_existing);

  const auto resumed = mlsr::test::mpirun_mlsr(2, args(out, checkpoints, "3600"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("resuming from sweep"), std::string::npos) << resumed.err;
  std::string why;
  EXPECT_TRUE(same_policy(dir_ + "/one.h5", out, &why)) << why;
}

// The car park strips (support/car_park_strip_problem.hpp, without the progress optimisation,
// which a distributed run does not apply), 4-D and 2-D, killed under `mpirun -np 2` in the
// abstraction and at the DP's points: the rerun's file is the one-process run's (the DP is
// rank-independent; the uninterrupted -np 2 run's equality with it is DistributedCheckpoint's
// and Distributed's). The stop points lie inside phases the run has (checked on its --json).
template <int dims>
class DistributedKillStrip : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!have_mpi) return;
    dir_ = make_temp_dir("mpi_kill" + std::to_string(dims) + "d");
    problem_ = dir_ + "/carpark" + std::to_string(dims) + "d.toml";
    write_file(problem_, mlsr::test::car_park_strip_problem(dims, "0"));
    const auto a = mlsr::test::mpirun_mlsr(0, "synth '" + problem_ + "' -o '" + dir_ + "/one.h5' --json");
    ready_ = a.exit_code == 0 && a.out.find("\"policy_steps_accepted\": 5,") != std::string::npos &&
             a.out.find(dims == 4 ? "\"upper_iterations\": 10," : "\"upper_iterations\": 8,") != std::string::npos;
    setup_errors_ = a.out + a.err;
  }
  static void TearDownTestSuite() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  void SetUp() override {
    SKIP_WITHOUT_MPI();
    ASSERT_TRUE(ready_) << setup_errors_;
  }
  void expect_resumes_bit_for_bit(const std::string& stop, bool resumes = true) {
    expect_killed_run_resumes(problem_, dir_, stop, {dir_ + "/one.h5"}, resumes);
  }
  inline static std::string dir_, problem_, setup_errors_;
  inline static bool ready_ = false;
};

using DistributedKill4d = DistributedKillStrip<4>;
using DistributedKill2d = DistributedKillStrip<2>;

TEST_F(DistributedKill4d, KilledInTheAbstractionRerunsBitForBit) { expect_resumes_bit_for_bit("abstraction", false); }
TEST_F(DistributedKill4d, KilledEarlyInValueIterationResumesBitForBit) { expect_resumes_bit_for_bit("value_iteration:3"); }
TEST_F(DistributedKill4d, KilledInAPolicyStepResumesBitForBit) { expect_resumes_bit_for_bit("policy_step:20"); }
TEST_F(DistributedKill4d, KilledInTheIntervalCheckResumesBitForBit) { expect_resumes_bit_for_bit("upper_check:5"); }
TEST_F(DistributedKill2d, KilledInTheAbstractionRerunsBitForBit) { expect_resumes_bit_for_bit("abstraction", false); }
TEST_F(DistributedKill2d, KilledEarlyInValueIterationResumesBitForBit) { expect_resumes_bit_for_bit("value_iteration:3"); }
TEST_F(DistributedKill2d, KilledInAPolicyStepResumesBitForBit) { expect_resumes_bit_for_bit("policy_step:20"); }
TEST_F(DistributedKill2d, KilledInTheIntervalCheckResumesBitForBit) { expect_resumes_bit_for_bit("upper_check:5"); }
