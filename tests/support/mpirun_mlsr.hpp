// For the `mpi` tests (tests/mpi/; MLSR_MPIEXEC defined in a build with MPI): `mlsr ARGS`
// under `mpirun -np processes` (0: one process without mpirun), with MLSR_TEST_STOP_AT=stop on
// every rank (empty: none). Oversubscribed, as root in CI, no cross-memory attach (as in
// test_distributed.cpp), one OpenMP thread a rank; `timeout` turns a deadlock into a failure.
// same_policy: scripts/policy_diff.py's verdict (bit for bit but for the timings) and its words.
#pragma once

#include <unistd.h>

#include <string>

#include "support/test_support.hpp"

namespace mlsr::test {

#ifdef MLSR_MPIEXEC
inline constexpr bool have_mpirun = true;
inline constexpr const char* mpiexec = MLSR_MPIEXEC;
#else
inline constexpr bool have_mpirun = false;  // a build without MPI: the tests skip
inline constexpr const char* mpiexec = "";
#endif

inline CommandResult mpirun_mlsr(int processes, const std::string& arguments, const std::string& stop = "") {
  std::string command = "OMP_NUM_THREADS=1 MLSR_TEST_STOP_AT='" + stop + "' timeout 120 ";
  if (processes > 0) {
    command += std::string("env OMPI_MCA_btl_vader_single_copy_mechanism=none ") + mpiexec + " -np " +
               std::to_string(processes) + " --oversubscribe -x MLSR_TEST_STOP_AT -x OMP_NUM_THREADS";
    if (geteuid() == 0) command += " --allow-run-as-root";
    command += " ";
  }
  return run_command(command + MLSR_BINARY + " " + arguments);
}

inline bool same_policy(const std::string& a, const std::string& b, std::string* why) {
  const auto r = run_command("/usr/bin/python3 '" + source_path("scripts/policy_diff.py") + "' '" + a + "' '" + b + "'");
  *why = r.out + r.err;
  return r.exit_code == 0;
}

}  // namespace mlsr::test
