// The policy steps' counts (docs/solver.md) reach `mlsr synth --json` and the policy file's
// /convergence group, equal to the DP's own counts; the reader refuses more GMRES products
// than sweeps and reads a file without the counts (older files) as 0.
#include <gtest/gtest.h>

#include <hdf5.h>

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/files/hdf5_seal.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

// The paper's car park: 5 policy steps under the default trigger.
struct Written {
  std::string dir, policy;
  nlohmann::json json;
};

const Written& written() {
  static const Written w = [] {
    Written k;
    k.dir = test::make_temp_dir("policy_step_counts");
    k.policy = k.dir + "/p.h5";
    const auto r = test::run_mlsr("synth " + test::source_path("experiments/carpark1d.toml") + " -o " + k.policy + " --json");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    k.json = nlohmann::json::parse(r.out);
    return k;
  }();
  return w;
}

TEST(PolicyStepCounts, SynthReportsTheDpCountsInJsonAndFile) {
  const Synthesis s = synthesize(load_problem(test::source_path("experiments/carpark1d.toml")));
  ASSERT_GT(s.dp.policy_steps_accepted, 0) << "the car park takes policy steps under the default trigger";
  ASSERT_GT(s.dp.policy_sweeps, 0);
  const nlohmann::json& j = written().json;
  EXPECT_EQ(j["policy_steps_accepted"].get<std::int64_t>(), s.dp.policy_steps_accepted);
  EXPECT_EQ(j["policy_steps_rejected"].get<std::int64_t>(), s.dp.policy_steps_rejected);
  EXPECT_EQ(j["policy_sweeps"].get<std::int64_t>(), s.dp.policy_sweeps);
  const PolicyTable t = read_policy_file(written().policy);
  EXPECT_EQ(t.policy_steps_accepted, s.dp.policy_steps_accepted);
  EXPECT_EQ(t.policy_steps_rejected, s.dp.policy_steps_rejected);
  EXPECT_EQ(t.policy_sweeps, s.dp.policy_sweeps);
  EXPECT_LE(t.policy_sweeps, t.iterations);
}

TEST(PolicyStepCounts, MoreProductsThanSweepsIsRefused) {
  PolicyTable t = read_policy_file(written().policy);
  t.policy_sweeps = t.iterations + 1;
  const std::string path = written().dir + "/too_many.h5";
  write_policy_file(path, t);
  try {
    read_policy_file(path);
    FAIL() << "a policy file with more policy sweeps than sweeps was read";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("/convergence/policy_sweeps"), std::string::npos) << what;
    EXPECT_NE(what.find("/convergence/iterations"), std::string::npos) << what;
  }
}

TEST(PolicyStepCounts, FileWithoutTheCountsReadsZero) {
  const std::string path = written().dir + "/older.h5";
  write_policy_file(path, read_policy_file(written().policy));
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0) << path;
  for (const char* name :
       {"/convergence/policy_steps_accepted", "/convergence/policy_steps_rejected", "/convergence/policy_sweeps"})
    EXPECT_GE(H5Ldelete(f, name, H5P_DEFAULT), 0) << name;
  H5Fclose(f);
  seal_hdf5_file(path);  // the edit broke the seal: seal it again, as if written so
  const PolicyTable t = read_policy_file(path);
  EXPECT_EQ(t.policy_steps_accepted, 0);
  EXPECT_EQ(t.policy_steps_rejected, 0);
  EXPECT_EQ(t.policy_sweeps, 0);
  EXPECT_EQ(t.value, read_policy_file(written().policy).value);
}

}  // namespace
}  // namespace mlsr
