// `mpirun -np 3 mlsr info` reports the DP's memory per process — that of the process that
// needs most, the one that gathers the result — and its refusal message is the one
// `mpirun -np 3 mlsr synth` stops with under the same limit (the same DpMemoryInput).
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

namespace {

#ifdef MLSR_MPIEXEC
constexpr bool have_mpi = true;
#else
constexpr bool have_mpi = false;
#define MLSR_MPIEXEC ""
#endif

// As in test_distributed.cpp: oversubscribed ranks, root allowed, no single-copy mechanism.
mlsr::test::CommandResult mlsr_under_mpirun(int processes, const std::string& arguments) {
  std::string command = std::string("OMP_NUM_THREADS=1 timeout 120 env OMPI_MCA_btl_vader_single_copy_mechanism=none ");
  if (processes > 0) {
    command += std::string(MLSR_MPIEXEC) + " -np " + std::to_string(processes) + " --oversubscribe";
    if (geteuid() == 0) command += " --allow-run-as-root";
    command += " ";
  }
  return mlsr::test::run_command(command + MLSR_BINARY + " " + arguments);
}

TEST(DistributedInfo, DpMemoryIsPerProcessAndTheFigureSynthRefusesWith) {
  if (!have_mpi) GTEST_SKIP() << "built without MPI: the distributed runs are not tested";
  const std::string dir = mlsr::test::make_temp_dir("info_dp_memory_mpi");
  const std::string path = mlsr::test::write_carpark_1000(dir);

  const auto one = mlsr_under_mpirun(0, "info --json " + path), three = mlsr_under_mpirun(3, "info --json " + path);
  ASSERT_EQ(one.exit_code, 0) << one.err;
  ASSERT_EQ(three.exit_code, 0) << three.err;
  const nlohmann::json a = nlohmann::json::parse(one.out), b = nlohmann::json::parse(three.out);
  ASSERT_EQ(b.at("processes").get<int>(), 3);
  const nlohmann::json& d = b.at("dp_memory");
  EXPECT_GE(d.at("cells").get<std::int64_t>(), 333);  // a slab of 1000 cells over 3 processes
  EXPECT_LE(d.at("cells").get<std::int64_t>(), 334);
  const auto needed = d.at("bytes_without_policy_steps").get<std::int64_t>();
  EXPECT_LT(needed, a.at("dp_memory").at("bytes_without_policy_steps").get<std::int64_t>());
  EXPECT_TRUE(d.at("fits").get<bool>());

  char gib[64];
  std::snprintf(gib, sizeof gib, "%.17g", 0.9 * static_cast<double>(needed) / (1 << 30));
  const auto limited = mlsr_under_mpirun(3, "info --json --memory-limit " + std::string(gib) + " " + path);
  ASSERT_EQ(limited.exit_code, 0) << limited.err;
  const nlohmann::json l = nlohmann::json::parse(limited.out);
  ASSERT_FALSE(l.at("dp_memory").at("fits").get<bool>()) << limited.out;
  const std::string message = l.at("dp_memory").at("does_not_fit").get<std::string>();
  EXPECT_NE(message.find("cells of this process"), std::string::npos) << message;
  EXPECT_NE(message.find("per process"), std::string::npos) << message;
  const auto refused =
      mlsr_under_mpirun(3, "synth " + path + " -o " + dir + "/p.h5 --memory-limit " + std::string(gib));
  EXPECT_NE(refused.exit_code, 0) << refused.err;
  EXPECT_NE(refused.err.find(message), std::string::npos) << "info: " << message << "\nsynth: " << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/p.h5"));
  std::filesystem::remove_all(dir);
}

}  // namespace
