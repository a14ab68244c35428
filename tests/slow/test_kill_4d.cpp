// A 4-D synthesis killed at five points (issue #36; docs/checkpoint.md): in the abstraction,
// early in value iteration, inside a policy step, in the interval check and at the start of the
// progress optimisation. Each point is a real kill (SIGKILL, raised by the process on itself
// through the hidden MLSR_TEST_STOP_AT, synth/pipeline/checkpoint_stage.hpp); the same command
// run again (killed with 2 threads, rerun with 1) writes the uninterrupted run's policy file
// bit for bit (scripts/policy_diff.py: everything but the timings) and removes the checkpoint
// folder. The same under mpirun: tests/mpi/test_distributed_checkpoint.cpp.
//
// The problem (support/car_park_strip_problem.hpp) is the car park on the first axis of a 4-D
// state: 1 600 cells, the separable abstraction, an unbounded reach-avoid formula, so that value
// iteration takes policy steps, the interval check runs several sweeps and the progress
// optimisation runs (checked on the uninterrupted run's --json, so that a change of the solver
// that skips a phase fails here instead of testing nothing). One run takes ~0.1 s in Release
// with one thread, each test ~0.6 s (most of it policy_diff.py's start). Label `slow` (not in
// the sanitizer pass): under ASan + UBSan one run takes ~4 s and each test 18–26 s.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/car_park_strip_problem.hpp"
#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;
using mlsr::test::make_temp_dir;
using mlsr::test::run_command;
using mlsr::test::run_mlsr;
using mlsr::test::source_path;
using mlsr::test::write_file;

// The stop points: before the N-th sweep of a DP phase, or at a named stage.
constexpr const char* early_sweeps = "value_iteration:3";
constexpr const char* in_a_policy_step = "policy_step:20";  // the second step (~15 products each)
constexpr const char* in_the_interval_check = "upper_check:5";

bool same_policy(const std::string& a, const std::string& b, std::string* why) {
  const auto r = run_command("/usr/bin/python3 '" + source_path("scripts/policy_diff.py") + "' '" + a + "' '" + b + "'");
  *why = r.out + r.err;
  return r.exit_code == 0;
}

class Kill4d : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = make_temp_dir("kill4d");
    problem_ = dir_ + "/carpark4d.toml";
    write_file(problem_, mlsr::test::car_park_strip_problem(4, "1e-4"));
    base_ = dir_ + "/base.h5";
    const auto r = run_mlsr("synth '" + problem_ + "' -o '" + base_ + "' --threads 1 --json");
    setup_errors_ = r.err;
    if (r.exit_code == 0) report_ = nlohmann::json::parse(r.out);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  void SetUp() override { ASSERT_FALSE(report_.is_null()) << setup_errors_; }

  static std::string synth(const std::string& out, const std::string& checkpoints, int threads) {
    return "synth '" + problem_ + "' -o '" + out + "' --threads " + std::to_string(threads) + " --checkpoint '" +
           checkpoints + "' --checkpoint-every 0";
  }
  // Killed at `stop`, then the same command: the uninterrupted run's file. `resumes`: the
  // killed run had written a checkpoint (a DP point), so the rerun says it resumes from it.
  static void expect_rerun_bit_for_bit(const std::string& stop, bool resumes) {
    const std::string tag = stop.substr(0, stop.find(':'));
    const std::string checkpoints = dir_ + "/ck_" + tag, out = dir_ + "/" + tag + ".h5";
    const auto killed =
        run_command("MLSR_TEST_STOP_AT='" + stop + "' " + mlsr::test::mlsr_binary() + " " + synth(out, checkpoints, 2));
    // SIGKILL: the shell reports 128 + 9, or the status is a signal's (exit_code −1).
    EXPECT_TRUE(killed.exit_code == 137 || killed.exit_code == -1)
        << stop << " was not reached (exit " << killed.exit_code << "): " << killed.err;
    EXPECT_FALSE(fs::exists(out)) << stop;
    EXPECT_EQ(fs::exists(checkpoints + "/dp_state.h5"), resumes) << stop;
    const auto rerun = run_mlsr(synth(out, checkpoints, 1));  // the values never depend on the thread count
    ASSERT_EQ(rerun.exit_code, 0) << stop << ": " << rerun.err;
    EXPECT_EQ(rerun.err.find("resuming from sweep") != std::string::npos, resumes) << stop << ": " << rerun.err;
    std::string why;
    EXPECT_TRUE(same_policy(base_, out, &why)) << stop << ": " << why;
    EXPECT_FALSE(fs::exists(checkpoints)) << stop << ": the folder is removed after the policy file is written";
  }
  static std::string dir_, problem_, base_, setup_errors_;
  static nlohmann::json report_;
};

std::string Kill4d::dir_, Kill4d::problem_, Kill4d::base_, Kill4d::setup_errors_;
nlohmann::json Kill4d::report_;

}  // namespace

// Every stop point lies inside a phase the run has: policy steps taken (and more products
// than the stop's 20), an interval check longer than 5 sweeps, the progress optimisation run.
TEST_F(Kill4d, TheUninterruptedRunReachesEveryStopPoint) {
  const auto& j = report_;
  EXPECT_EQ(j["num_cells"].get<long long>(), 1600);
  EXPECT_GT(j["policy_steps_accepted"].get<long long>(), 1) << j.dump();
  EXPECT_GT(j["policy_sweeps"].get<long long>(), 20) << j.dump();
  EXPECT_GT(j["upper_iterations"].get<long long>(), 5) << j.dump();
  EXPECT_GT(j["dp_phases"]["value_iteration"]["sweeps"].get<long long>(), 3) << j.dump();
  EXPECT_TRUE(j["progress"].is_object() && j["progress"]["sweeps"].get<long long>() > 0) << j.dump();
  EXPECT_GT(j["bound_at_initial_state"].get<double>(), 0.3) << "the problem is not a trivial one";
  // A checkpointing run that is not stopped writes the plain run's file.
  const std::string out = dir_ + "/plain.h5", checkpoints = dir_ + "/ck_plain";
  const auto r = run_mlsr(synth(out, checkpoints, 1));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string why;
  EXPECT_TRUE(same_policy(base_, out, &why)) << why;
  EXPECT_FALSE(fs::exists(checkpoints));
}

TEST_F(Kill4d, KilledInTheAbstractionRerunsBitForBit) { expect_rerun_bit_for_bit("abstraction", false); }
TEST_F(Kill4d, KilledEarlyInValueIterationResumesBitForBit) { expect_rerun_bit_for_bit(early_sweeps, true); }
TEST_F(Kill4d, KilledInAPolicyStepResumesBitForBit) { expect_rerun_bit_for_bit(in_a_policy_step, true); }
TEST_F(Kill4d, KilledInTheIntervalCheckResumesBitForBit) { expect_rerun_bit_for_bit(in_the_interval_check, true); }
TEST_F(Kill4d, KilledAtTheProgressOptimisationResumesBitForBit) { expect_rerun_bit_for_bit("progress", true); }
