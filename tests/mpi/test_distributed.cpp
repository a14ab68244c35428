// The distributed runs (docs/distributed.md) against one process: `mpirun -np N mlsr synth`
// must write the values and policy of the single-process run bit for bit (exact and snapped
// and separable abstractions, even and uneven slabs; also on problems that take policy steps,
// whose counts must be those of one process), `mpirun mlsr verify` must report the same counts,
// an error on one rank must end every rank with exit code 1, one message and no file, and
// the row sums of DpCommunication must equal the serial sum exactly; so must the combinations of
// grid relations and interfaces with [reduction].
//
// Skipped (GTEST_SKIP, with the reason) only in a build without MPI.
#include <unistd.h>


#include <cstdint>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/files/policy_table.hpp"
#include "support/test_support.hpp"

namespace {

using mlsr::test::make_temp_dir;
using mlsr::test::read_file;
using mlsr::test::source_path;
using mlsr::test::write_file;

#ifdef MLSR_MPIEXEC
constexpr bool have_mpi = true;
#else
constexpr bool have_mpi = false;
#define MLSR_MPIEXEC ""
#define MLSR_ROW_SUM_PROGRAM ""
#endif

#define SKIP_WITHOUT_MPI()                                                                                  \
  if (!have_mpi) GTEST_SKIP() << "built without MPI (install libopenmpi-dev openmpi-bin, scripts/install-deps.sh, " \
                                 "and reconfigure): the distributed runs are not tested"

// mpirun with what Open MPI needs in a container: oversubscription (2 cores), running as root
// (CI), and no cross-memory-attach single copy (ptrace is often not permitted there).
std::string mpirun(int processes) {
  // `timeout`: a deadlock fails the test instead of hanging CI.
  std::string command = std::string("timeout 120 env OMPI_MCA_btl_vader_single_copy_mechanism=none ") + MLSR_MPIEXEC +
                        " -np " +
                        std::to_string(processes) + " --oversubscribe";
  if (geteuid() == 0) command += " --allow-run-as-root";
  return command;
}

using Outcome = mlsr::test::CommandResult;

// The problems of these tests without the progress optimisation after the bound (docs/solver.md):
// a distributed run does not apply it, and these tests compare the DP's values and policy with one
// process bit for bit.
std::string without_progress(std::string text) {
  const auto at = text.find("\n[synthesis]\n");
  if (at == std::string::npos) return text + "\n[synthesis]\nprogress_slack = 0\n";
  return text.insert(at + 13, "progress_slack = 0\n");
}

// mlsr under mpirun with `processes` ranks (0: without mpirun). Two threads per run so that
// the oversubscribed ranks do not fight over the cores more than needed.
Outcome mlsr(int processes, const std::string& arguments) {
  const std::string binary = std::string(MLSR_BINARY) + " " + arguments;
  return mlsr::test::run_command("OMP_NUM_THREADS=1 " + (processes > 0 ? mpirun(processes) + " " + binary : binary));
}

// The 2-D car park (40 × 40 cells, 9 inputs, 2 layers) with the given abstraction method.
std::string car_park(const std::string& dir, const std::string& method) {
  std::string text = read_file(source_path("experiments/carpark2d.toml"));
  const std::string section = "[abstraction]\n";
  const auto at = text.find(section);
  EXPECT_NE(at, std::string::npos) << "experiments/carpark2d.toml has no [abstraction] section";
  text.insert(at + section.size(), "method = \"" + method + "\"\n");
  const std::string path = dir + "/carpark2d_" + method + ".toml";
  write_file(path, without_progress(text));
  return path;
}

void expect_same_policy(const std::string& one, const std::string& many) {
  const mlsr::PolicyTable a = mlsr::read_policy_file(one), b = mlsr::read_policy_file(many);
  ASSERT_FALSE(a.value.empty());
  EXPECT_EQ(a.value, b.value) << "values differ from the single-process run";
  EXPECT_EQ(a.input, b.input) << "inputs differ from the single-process run";
  EXPECT_EQ(a.next_layer, b.next_layer) << "next layers differ from the single-process run";
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.evaluation_iterations, b.evaluation_iterations);
  EXPECT_EQ(a.certified, b.certified);
  EXPECT_EQ(a.extrapolations_accepted, b.extrapolations_accepted);
  EXPECT_EQ(a.policy_steps_accepted, b.policy_steps_accepted);
  EXPECT_EQ(a.policy_steps_rejected, b.policy_steps_rejected);
  EXPECT_EQ(a.policy_sweeps, b.policy_sweeps);
  EXPECT_EQ(a.upper_iterations, b.upper_iterations);
  EXPECT_EQ(a.gap, b.gap) << "the interval check's gap differs from the single-process run";
  EXPECT_EQ(a.initial_lower_bound, b.initial_lower_bound) << "bounds at the cell centres differ";
  // The bound within the verifier's horizon (synth/dp/horizon_bound.hpp), evaluated on the slabs.
  EXPECT_GT(a.horizon, 0);
  EXPECT_EQ(a.horizon, b.horizon);
  EXPECT_EQ(a.horizon_sweeps, b.horizon_sweeps);
  EXPECT_EQ(a.horizon_value, b.horizon_value) << "the bound within the horizon differs from the single-process run";
  EXPECT_EQ(a.initial_horizon_bound, b.initial_horizon_bound);
  EXPECT_EQ(a.max_truncation_bound, b.max_truncation_bound);
  EXPECT_EQ(a.max_truncated_mass, b.max_truncated_mass);
  EXPECT_EQ(a.cover, b.cover);
}

void compare_synthesis(const std::string& method, int processes) {
  const std::string dir = make_temp_dir("mpi-" + method);
  const std::string problem = car_park(dir, method);
  const Outcome one = mlsr(0, "synth " + problem + " -o " + dir + "/one.h5");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Outcome many = mlsr(processes, "synth " + problem + " -o " + dir + "/many.h5 --json");
  ASSERT_EQ(many.exit_code, 0) << many.err;
  const nlohmann::json j = nlohmann::json::parse(many.out);
  EXPECT_EQ(j["processes"].get<int>(), processes);
  EXPECT_EQ(j["abstraction_method"].get<std::string>(), method) << many.out;
  EXPECT_GT(j["halo_bytes_per_sweep"].get<std::int64_t>(), 0);
  EXPECT_EQ(j["peak_memory_bytes_by_process"].size(), static_cast<size_t>(processes));
  expect_same_policy(dir + "/one.h5", dir + "/many.h5");
  std::filesystem::remove_all(dir);
}

TEST(Distributed, ExactMatchesOneProcessWithTwoRanks) {
  SKIP_WITHOUT_MPI();
  compare_synthesis("exact", 2);
}

// 40 rows over 3 ranks: slabs of 13, 13 and 14 rows.
TEST(Distributed, SnappedMatchesOneProcessWithThreeRanks) {
  SKIP_WITHOUT_MPI();
  compare_synthesis("snapped", 3);
}

TEST(Distributed, SnappedMatchesOneProcessWithTwoRanks) {
  SKIP_WITHOUT_MPI();
  compare_synthesis("snapped", 2);
}

// The JSON report without what measures the run (time, threads, the output path).
nlohmann::json verify_counts(const std::string& out) {
  nlohmann::json j = nlohmann::json::parse(out);
  for (const char* key : {"seconds", "threads", "output"}) j.erase(key);
  return j;
}

TEST(Distributed, VerifySplitMatchesOneProcess) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-verify");
  const std::string problem = car_park(dir, "snapped");
  ASSERT_EQ(mlsr(0, "synth " + problem + " -o " + dir + "/p.h5").exit_code, 0);
  const std::string args = "verify " + dir + "/p.h5 --samples 50 --every 97 --json";
  const Outcome one = mlsr(0, args + " -o " + dir + "/one.verify.h5");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Outcome many = mlsr(2, args + " -o " + dir + "/many.verify.h5");
  ASSERT_EQ(many.exit_code, 0) << many.err;
  const nlohmann::json a = verify_counts(one.out), b = verify_counts(many.out);
  EXPECT_GT(a["total_steps"].get<std::int64_t>(), 0);
  EXPECT_GT(a["initial_states"].size(), 1u) << "the split needs several initial states";
  EXPECT_EQ(a, b) << "one process:\n" << a.dump(1) << "\ntwo:\n" << b.dump(1);
  EXPECT_TRUE(std::filesystem::exists(dir + "/many.verify.h5"));
  std::filesystem::remove_all(dir);
}

// Every combination of grid relation and interface with [reduction] (issue 24): a box grid layer
// with a box R_r (experiments/benchmarks/bas4d_reduced_box_grid.toml), alone and with an
// optimised grid gain, writes the single-process policy under two ranks.
TEST(Distributed, ReductionCombinationsMatchOneProcess) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-reduction-combinations");
  const std::string text = without_progress(read_file(source_path("experiments/benchmarks/bas4d_reduced_box_grid.toml")));
  for (const std::string extra : {"", "\n[interface]\nfeedback = \"optimised\"\nmargin = [0.3]\n"}) {
    const std::string problem = dir + "/problem.toml";
    write_file(problem, text + extra);
    const Outcome one = mlsr(0, "synth " + problem + " -o " + dir + "/one.h5");
    ASSERT_EQ(one.exit_code, 0) << one.err;
    const Outcome many = mlsr(2, "synth " + problem + " -o " + dir + "/many.h5");
    ASSERT_EQ(many.exit_code, 0) << many.err;
    expect_same_policy(dir + "/one.h5", dir + "/many.h5");
    EXPECT_EQ(mlsr::read_policy_file(dir + "/many.h5").K.empty(), extra.empty());
  }
  std::filesystem::remove_all(dir);
}

// Rank 0 alone fails (its output directory does not exist) while the other rank waits for it
// in a collective: every rank must end, with exit code 1, the message once and no file.
TEST(Distributed, ErrorOnOneRankEndsAllRanks) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-error");
  const std::string problem = car_park(dir, "snapped");
  const std::string output = dir + "/missing/p.h5";
  const Outcome r = mlsr(2, "synth " + problem + " -o " + output);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  const std::string needle = "mlsr (process 0 of 2): ";
  const auto first = r.err.find(needle);
  ASSERT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(needle, first + 1), std::string::npos) << "the message is printed more than once:\n" << r.err;
  EXPECT_EQ(r.err.find("mlsr (process 1 of 2)"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(output));
  std::filesystem::remove_all(dir);
}

// `mpirun -np processes mlsr synth problem` on a grid with fewer axis-0 rows than that: exit
// code 1, the message once, no file.
void expect_too_many_ranks_error(const std::string& problem, const std::string& dir, int processes) {
  const Outcome r = mlsr(processes, "synth " + problem + " -o " + dir + "/p.h5");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  const std::string needle = "fewer than the " + std::to_string(processes) + " processes";
  const auto first = r.err.find(needle);
  ASSERT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(needle, first + 1), std::string::npos) << "the message is printed more than once:\n" << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/p.h5"));
}

// An input error that every rank sees (a grid with fewer axis-0 rows than ranks) is reported
// once, with exit code 1.
TEST(Distributed, TooManyRanksForTheGridIsOneError) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-rows");
  std::string text = read_file(car_park(dir, "exact"));
  const std::string cells = "cells = [40, 40]";
  ASSERT_NE(text.find(cells), std::string::npos);
  text.replace(text.find(cells), cells.size(), "cells = [2, 40]");
  write_file(dir + "/thin.toml", text);  // car_park's text: without progress already
  expect_too_many_ranks_error(dir + "/thin.toml", dir, 3);
  std::filesystem::remove_all(dir);
}

// --memory-limit is per process: the exact abstraction of the car park (≈ 73 MiB bound) is
// refused by one process under 40 MiB and runs over 4 processes (≈ 18 MiB per slab) under
// the same limit, with the values and policy of the unlimited single-process run.
TEST(Distributed, MemoryLimitIsPerProcess) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-memory");
  const std::string problem = car_park(dir, "exact");
  const std::string limit = " --memory-limit " + std::to_string(40.0 / 1024.0);
  const Outcome refused = mlsr(0, "synth " + problem + " -o " + dir + "/refused.h5" + limit);
  EXPECT_EQ(refused.exit_code, 1) << refused.err;
  EXPECT_NE(refused.err.find("does not fit"), std::string::npos) << refused.err;
  const Outcome many = mlsr(4, "synth " + problem + " -o " + dir + "/many.h5" + limit);
  ASSERT_EQ(many.exit_code, 0) << many.err;
  ASSERT_EQ(mlsr(0, "synth " + problem + " -o " + dir + "/one.h5").exit_code, 0);
  expect_same_policy(dir + "/one.h5", dir + "/many.h5");
  // `mlsr info` under mpirun reports the per-process bound (of the largest slab), once.
  const Outcome info_one = mlsr(0, "info " + problem + " --json"), info_many = mlsr(4, "info " + problem + " --json");
  ASSERT_EQ(info_one.exit_code, 0) << info_one.err;
  ASSERT_EQ(info_many.exit_code, 0) << info_many.err;
  const nlohmann::json a = nlohmann::json::parse(info_one.out), b = nlohmann::json::parse(info_many.out);
  EXPECT_EQ(b["processes"].get<int>(), 4);
  EXPECT_LE(4 * b["memory_bytes_bound"].get<std::int64_t>(), a["memory_bytes_bound"].get<std::int64_t>() * 11 / 10)
      << info_many.out;
  std::filesystem::remove_all(dir);
}

// The separable factors are whole on every rank; the last contraction writes the slab's rows.
TEST(Distributed, SeparableMatchesOneProcessWithThreeRanks) {
  SKIP_WITHOUT_MPI();
  compare_synthesis("separable", 3);
}

// Problems that take policy steps (docs/solver.md) under the default trigger, so that the
// GMRES dot products go through DpCommunication::sum_rows.
//
// A strip: the 1-D car park's dynamics on axis 0 (200 rows of 0.1) and a second axis of 4
// cells that the dynamics forget (x₁⁺ = 0.02 w₁) and the regions span, so that each axis-0
// row sums 4 cells. Both layers are nearly δ = 0 on axis 0, so value iteration is slow there.
std::string strip(const std::string& dir, const std::string& method) {
  const std::string text = "name = \"strip\"\n"
                           "[model]\n"
                           "A = [[0.9, 0.0], [0.0, 0.0]]\n"
                           "B = [[0.5], [0.0]]\n"
                           "C = [[1.0, 0.0], [0.0, 1.0]]\n"
                           "Bw = [[1.0, 0.0], [0.0, 0.02]]\n"
                           "[state_space]\n"
                           "lower = [-10.0, -0.2]\n"
                           "upper = [10.0, 0.2]\n"
                           "cells = [200, 4]\n"
                           "[inputs]\n"
                           "lower = [-1.0]\n"
                           "upper = [1.0]\n"
                           "points = [7]\n"
                           "[abstraction]\n"
                           "method = \"" + method + "\"\n"
                           "[spec]\n"
                           "formula = \"!p2 U p1\"\n"
                           "[spec.regions.p1]\n"
                           "lower = [5.0, -100.0]\n"
                           "upper = [6.0, 100.0]\n"
                           "[spec.regions.p2]\n"
                           "lower = [6.0, -100.0]\n"
                           "upper = [10.0, 100.0]\n"
                           "[[layers]]\n"
                           "epsilon = 0.5\n"
                           "[[layers]]\n"
                           "epsilon = 0.1984\n"
                           "cover = { lower = [0.0, -0.2], upper = [10.0, 0.2] }\n"
                           "[similarity]\n"
                           "D = [[1.0, 0.0], [0.0, 1.0]]\n"
                           "[synthesis]\n"
                           "initial_state = [-8.0, 0.0]\n";
  const std::string path = dir + "/strip_" + method + ".toml";
  write_file(path, without_progress(text));
  return path;
}

// The paper's 1-D car park (experiments/carpark1d.toml) at 1000 cells of 0.02.
std::string car_park_1d(const std::string& dir, const std::string& method) {
  std::string text = read_file(source_path("experiments/carpark1d.toml"));
  const std::string cells = "cells = [200]";
  const auto at = text.find(cells);
  EXPECT_NE(at, std::string::npos) << "experiments/carpark1d.toml has no " << cells;
  if (at != std::string::npos) text.replace(at, cells.size(), "cells = [1000]");
  text += "\n[abstraction]\nmethod = \"" + method + "\"\n";
  const std::string path = dir + "/carpark1d_" + method + ".toml";
  write_file(path, without_progress(text));
  return path;
}

// Under mpirun with 1, 2 and 3 ranks the policy steps, their products, the bound at x0, the
// gap and every value and choice are those of one process, bit for bit; the one-process run
// uses `method` (auto's choice where the problem asks for auto) and, with `steps`, takes
// policy steps.
void compare_with_one_process(const std::string& tag, const std::string& problem, const std::string& method, bool steps) {
  const std::string dir = std::filesystem::path(problem).parent_path().string();
  const Outcome one = mlsr(0, "synth " + problem + " -o " + dir + "/one.h5 --json");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const nlohmann::json a = nlohmann::json::parse(one.out);
  ASSERT_EQ(a["abstraction_method"].get<std::string>(), method) << one.out;
  if (steps) {
    ASSERT_GT(a["policy_steps_accepted"].get<std::int64_t>(), 0) << tag << ": no policy step taken: the test would not "
                                                               << "cover them\n" << one.out;
    ASSERT_GT(a["policy_sweeps"].get<std::int64_t>(), 0) << one.out;
  }
  ASSERT_GT(a["bound_at_initial_state"].get<double>(), 0.0) << one.out;
  const mlsr::PolicyTable file = mlsr::read_policy_file(dir + "/one.h5");
  EXPECT_EQ(file.policy_steps_accepted, a["policy_steps_accepted"].get<std::int64_t>());
  EXPECT_EQ(file.policy_sweeps, a["policy_sweeps"].get<std::int64_t>());
  for (int processes : {1, 2, 3}) {
    SCOPED_TRACE(std::to_string(processes) + " processes");
    const std::string output = dir + "/many" + std::to_string(processes) + ".h5";
    const Outcome many = mlsr(processes, "synth " + problem + " -o " + output + " --json");
    ASSERT_EQ(many.exit_code, 0) << many.err;
    const nlohmann::json b = nlohmann::json::parse(many.out);
    EXPECT_EQ(b["processes"].get<int>(), processes);
    EXPECT_EQ(b["abstraction_method"].get<std::string>(), method) << many.out;
    for (const char* key : {"policy_steps_accepted", "policy_steps_rejected", "policy_sweeps", "iterations",
                            "upper_iterations", "sweeps", "nonzeros"})
      EXPECT_EQ(b[key].get<std::int64_t>(), a[key].get<std::int64_t>()) << key;
    // nlohmann::json prints doubles round-trip exactly: equal parsed numbers are equal bits.
    for (const char* key : {"bound_at_initial_state", "gap", "residual", "dropped_mass_bound"})
      EXPECT_EQ(b[key].get<double>(), a[key].get<double>()) << key;
    if (a.contains("blocks")) {  // the block mode: its blocks and the structure's work, whole-grid figures
      EXPECT_EQ(b["blocks"], a["blocks"]);
      EXPECT_EQ(b["block_multiply_adds_per_sweep"].get<double>(), a["block_multiply_adds_per_sweep"].get<double>());
      EXPECT_GE(b["block_multiply_adds_done"].get<double>(), a["block_multiply_adds_done"].get<double>())
          << "the ranks' stages b ≥ 1 overlap on the read rows: at least the one process's work";
    }
    expect_same_policy(dir + "/one.h5", output);
  }
}

// The same for a problem of problem_file(dir, method) that takes policy steps.
void compare_policy_steps(const std::string& tag, const std::string& method,
                          std::string (*problem_file)(const std::string&, const std::string&)) {
  const std::string dir = make_temp_dir("mpi-steps-" + tag);
  compare_with_one_process(tag, problem_file(dir, method), method, true);
  std::filesystem::remove_all(dir);
}

TEST(Distributed, PolicyStepsMatchOneProcessExact) {
  SKIP_WITHOUT_MPI();
  compare_policy_steps("exact", "exact", strip);
}

TEST(Distributed, PolicyStepsMatchOneProcessSeparable) {
  SKIP_WITHOUT_MPI();
  compare_policy_steps("separable", "separable", strip);
}

// The strip takes no steps in the snapped mode (its bound is 0 there); the 1-D car park does.
TEST(Distributed, PolicyStepsMatchOneProcessSnapped) {
  SKIP_WITHOUT_MPI();
  compare_policy_steps("snapped", "snapped", car_park_1d);
}

// The block mode (docs/abstraction-modes.md, "block"): the block rows whole on every rank, the
// slab's contraction over its read rows (docs/distributed.md).
//
// A miniature of the 4-D building (experiments/benchmarks/bas4d.toml: each zone coupled to its
// radiator only, blocks {x1, x3} {x2, x4}, a permuted layout) on 30 × 24 × 7 × 5 cells with the
// comfort band widened to [19, 21] and ε = 0.4 for that grid (δ ≈ 4·10⁻¹⁰); auto picks block.
std::string building(const std::string& dir) {
  std::string text = read_file(source_path("experiments/benchmarks/bas4d.toml"));
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"cells = [100, 100, 14, 14]", "cells = [30, 24, 7, 5]"},
                                 {"lower = [19.5, 19.5]\nupper = [20.5, 20.5]", "lower = [19.0, 19.0]\nupper = [21.0, 21.0]"},
                                 {"epsilon = 0.2\n", "epsilon = 0.4\n"},
                                 {"method = \"auto\"", "method = \"auto\""}}) {  // (auto is what the test is about)
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "experiments/benchmarks/bas4d.toml has no " << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
  }
  const std::string path = dir + "/building.toml";
  write_file(path, without_progress(text));
  return path;
}

// The strip with a third coordinate coupled to the first: blocks {x1, x3} {x2}; 200 axis-0 rows.
std::string strip_block(const std::string& dir, const std::string& method) {
  std::string text = read_file(strip(dir, method));
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"A = [[0.9, 0.0], [0.0, 0.0]]",
                                                                     "A = [[0.9, 0.0, 0.02], [0.0, 0.0, 0.0], [0.02, 0.0, 0.3]]"},
                                 {"B = [[0.5], [0.0]]", "B = [[0.5], [0.0], [0.0]]"},
                                 {"C = [[1.0, 0.0], [0.0, 1.0]]", "C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]"},
                                 {"Bw = [[1.0, 0.0], [0.0, 0.02]]", "Bw = [[1.0, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.3]]"},
                                 {"lower = [-10.0, -0.2]", "lower = [-10.0, -0.2, -1.5]"},
                                 {"upper = [10.0, 0.2]", "upper = [10.0, 0.2, 1.5]"},
                                 {"cells = [200, 4]", "cells = [200, 4, 5]"},
                                 {"cover = { lower = [0.0, -0.2], upper = [10.0, 0.2] }",
                                  "cover = { lower = [0.0, -0.2, -1.5], upper = [10.0, 0.2, 1.5] }"},
                                 {"[similarity]\nD = [[1.0, 0.0], [0.0, 1.0]]\n", ""},
                                 {"initial_state = [-8.0, 0.0]", "initial_state = [-8.0, 0.0, 0.0]"}}) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "the strip has no " << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
  }
  const std::string path = dir + "/strip_block.toml";
  write_file(path, text);
  return path;
}

// The same strip with the forgetful axis first, on 3 cells: blocks {x1} {x2, x3}, so that 3
// ranks hold one axis-0 row each (and 4 ranks are one error, as for the other modes).
std::string strip_across(const std::string& dir) {
  const std::string text = "name = \"strip_across\"\n"
                           "[model]\n"
                           "A = [[0.0, 0.0, 0.0], [0.0, 0.9, 0.02], [0.0, 0.02, 0.3]]\n"
                           "B = [[0.0], [0.5], [0.0]]\n"
                           "C = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]\n"
                           "Bw = [[0.02, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.3]]\n"
                           "[state_space]\n"
                           "lower = [-0.2, -10.0, -1.5]\n"
                           "upper = [0.2, 10.0, 1.5]\n"
                           "cells = [3, 200, 5]\n"
                           "[inputs]\n"
                           "lower = [-1.0]\n"
                           "upper = [1.0]\n"
                           "points = [7]\n"
                           "[abstraction]\n"
                           "method = \"block\"\n"
                           "[spec]\n"
                           "formula = \"!p2 U p1\"\n"
                           "[spec.regions.p1]\n"
                           "lower = [5.0, -100.0]\n"
                           "upper = [6.0, 100.0]\n"
                           "[spec.regions.p2]\n"
                           "lower = [6.0, -100.0]\n"
                           "upper = [10.0, 100.0]\n"
                           "[[layers]]\n"
                           "epsilon = 0.5\n"
                           "[[layers]]\n"
                           "epsilon = 0.1984\n"
                           "cover = { lower = [-0.2, 0.0, -1.5], upper = [0.2, 10.0, 1.5] }\n"
                           "[synthesis]\n"
                           "initial_state = [0.0, -8.0, 0.0]\n";
  const std::string path = dir + "/strip_across.toml";
  write_file(path, without_progress(text));
  return path;
}

// auto picks block under mpirun as in one process (it no longer falls back), and 1, 2 and 3
// ranks (30 rows: slabs of 15 / 10 rows) give the single-process file; the DP's memory
// check is per process: a limit one process refuses admits 3 processes.
TEST(Distributed, BlockMatchesOneProcessWithOneTwoAndThreeRanks) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-block");
  const std::string problem = building(dir);
  compare_with_one_process("block", problem, "block", false);
  const Outcome info_one = mlsr(0, "info " + problem + " --json"), info_many = mlsr(3, "info " + problem + " --json");
  ASSERT_EQ(info_one.exit_code, 0) << info_one.err;
  ASSERT_EQ(info_many.exit_code, 0) << info_many.err;
  const nlohmann::json a = nlohmann::json::parse(info_one.out), b = nlohmann::json::parse(info_many.out);
  EXPECT_EQ(b["abstraction_method"].get<std::string>(), "block") << info_many.out;
  const auto one_bytes = a["dp_memory"]["bytes_without_policy_steps"].get<double>();
  const auto many_bytes = b["dp_memory"]["bytes_without_policy_steps"].get<double>();
  EXPECT_LT(many_bytes, 0.6 * one_bytes) << "per process: the slab's arrays";
  EXPECT_LT(b["dp_memory"]["components"]["stage_cache"].get<double>(), a["dp_memory"]["components"]["stage_cache"].get<double>())
      << "the block work arrays are the slab's";
  const std::string limit = " --memory-limit " + std::to_string(0.8 * one_bytes / (1 << 30));
  const Outcome refused = mlsr(0, "synth " + problem + " -o " + dir + "/refused.h5" + limit);
  EXPECT_EQ(refused.exit_code, 1) << refused.err;
  EXPECT_NE(refused.err.find("the dynamic program needs about"), std::string::npos) << refused.err;
  const Outcome admitted = mlsr(3, "synth " + problem + " -o " + dir + "/admitted.h5" + limit);
  ASSERT_EQ(admitted.exit_code, 0) << admitted.err;
  expect_same_policy(dir + "/one.h5", dir + "/admitted.h5");
  std::filesystem::remove_all(dir);
}

// 200 rows over 1, 2, 3 ranks, two layers, policy steps taken (GMRES sums over the rows).
TEST(Distributed, PolicyStepsMatchOneProcessBlock) {
  SKIP_WITHOUT_MPI();
  compare_policy_steps("block", "block", strip_block);
}

// Slabs of one axis-0 row (3 ranks on 3 rows; 2 ranks: 1 and 2 rows), each reading the whole
// grid through its halo; 4 ranks on 3 rows are one error, as in every mode.
TEST(Distributed, BlockSlabsOfOneRowMatchOneProcess) {
  SKIP_WITHOUT_MPI();
  const std::string dir = make_temp_dir("mpi-block-rows");
  const std::string problem = strip_across(dir);
  compare_with_one_process("block-rows", problem, "block", true);
  expect_too_many_ranks_error(problem, dir, 4);
  std::filesystem::remove_all(dir);
}

// DpCommunication::sum_rows over 3 ranks (uneven slabs) equals the serial sum of the rows in
// ascending order exactly; the program (tests/mpi/worker) exits 0 only then.
TEST(Distributed, RowSumsEqualTheSerialSum) {
  SKIP_WITHOUT_MPI();
  const Outcome r = mlsr::test::run_command(mpirun(3) + " " + MLSR_ROW_SUM_PROGRAM);
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("row sums equal"), std::string::npos) << r.out << r.err;
}

}  // namespace
