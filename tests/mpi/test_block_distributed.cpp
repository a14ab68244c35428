// The block mode runs in one process (docs/abstraction-modes.md, "block"): under
// `mpirun -np 2` a problem that forces method = "block" exits 1 with one clear message and
// writes nothing; with method = "auto" the distributed run picks another mode and says why.
#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

namespace {

#ifdef MLSR_MPIEXEC
constexpr bool block_have_mpi = true;
#else
constexpr bool block_have_mpi = false;
#define MLSR_MPIEXEC ""
#endif

// A 3-D system with blocks {x1, x2} {x3}: auto picks block in one process.
std::string blocks_3d(const std::string& method) {
  return "[model]\nA = [[0.8, 0.25, 0.0], [-0.15, 0.75, 0.0], [0.0, 0.0, 0.7]]\n"
         "B = [[0.6, 0.0], [0.1, 0.5], [0.0, 0.3]]\nC = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n"
         "Bw = [[0.5, 0.0, 0.0], [0.0, 0.4, 0.0], [0.0, 0.0, 0.4]]\n"
         "[state_space]\nlower = [-3.0, -2.0, -2.0]\nupper = [3.0, 2.5, 2.0]\ncells = [12, 9, 5]\n"
         "[inputs]\nlower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [3, 3]\n"
         "[abstraction]\ntolerance = 1e-9\nmethod = \"" + method + "\"\n"
         "[spec]\nformula = \"!b U a\"\n[spec.regions.a]\nlower = [0.0, -2.0, -1.0]\nupper = [3.0, 1.0, 1.0]\n"
         "[spec.regions.b]\nlower = [-1.0, 1.2, -2.0]\nupper = [0.5, 2.5, 2.0]\n[[layers]]\nepsilon = 0.8\n";
}

mlsr::test::CommandResult under_mpirun(int processes, const std::string& arguments) {
  std::string command = std::string("OMP_NUM_THREADS=1 timeout 120 env OMPI_MCA_btl_vader_single_copy_mechanism=none ") +
                        MLSR_MPIEXEC + " -np " + std::to_string(processes) + " --oversubscribe";
  if (geteuid() == 0) command += " --allow-run-as-root";
  return mlsr::test::run_command(command + " " + MLSR_BINARY + " " + arguments);
}

TEST(DistributedBlock, ForcedBlockIsOneClearErrorAndAutoPicksAnotherMode) {
  if (!block_have_mpi) GTEST_SKIP() << "built without MPI: the distributed runs are not tested";
  const std::string dir = mlsr::test::make_temp_dir("mpi-block");
  mlsr::test::write_file(dir + "/block.toml", blocks_3d("block"));
  const auto forced = under_mpirun(2, "synth " + dir + "/block.toml -o " + dir + "/block.h5");
  EXPECT_EQ(forced.exit_code, 1) << forced.err;
  const std::string needle = "abstraction.method = \"block\": the block mode runs in one process (mpirun -np 2)";
  const auto first = forced.err.find(needle);
  ASSERT_NE(first, std::string::npos) << forced.err;
  // Rank 0 prints and aborts; the other rank waits 1 s first (cli/main.cpp) and is normally
  // ended by the abort — under a loaded machine it may print too: at most once per process.
  const auto second = forced.err.find(needle, first + 1);
  if (second != std::string::npos) {
    EXPECT_EQ(forced.err.find(needle, second + 1), std::string::npos) << "printed more than once per process:\n" << forced.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/block.h5"));

  mlsr::test::write_file(dir + "/auto.toml", blocks_3d("auto"));
  const auto one = mlsr::test::run_command(std::string(MLSR_BINARY) + " synth " + dir + "/auto.toml -o " + dir + "/one.h5 --json");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_EQ(nlohmann::json::parse(one.out)["abstraction_method"], "block") << one.out;
  const auto two = under_mpirun(2, "synth " + dir + "/auto.toml -o " + dir + "/two.h5 --json");
  ASSERT_EQ(two.exit_code, 0) << two.err;
  const auto j = nlohmann::json::parse(two.out);
  EXPECT_NE(j["abstraction_method"], "block") << two.out;
  EXPECT_NE(j["abstraction_choice"].get<std::string>().find("not under mpirun"), std::string::npos) << two.out;
  std::filesystem::remove_all(dir);
}

}  // namespace
