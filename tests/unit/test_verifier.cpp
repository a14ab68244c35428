// The Monte-Carlo verifier (verify/verifier.hpp, statistics.hpp, verify_file.hpp and
// `mlsr verify`, SPEC §8, §11): Clopper–Pearson values, reproducibility for any thread
// count (down to every dataset of VERIFY.h5), the JSON and exit codes, and power: a
// policy whose claims are false is flagged.
#include <gtest/gtest.h>

#include <H5Cpp.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "support/test_support.hpp"
#include "verify/statistics.hpp"
#include "verify/verifier.hpp"
#include "verify/verify_file.hpp"

namespace mlsr::verify_test {

PolicyTable make_line_table(double noise, int switch_from_1);  // test_refined_controller.cpp

namespace {

// The hand-made table with honest claims: layer 2 has value 0 (so it is never chosen)
// and layer 1 claims 0.05, far below the real success probability from every cell.
PolicyTable sound_line_table() {
  PolicyTable t = make_line_table(1.5, 0);
  for (int q = 0; q < t.num_states(); ++q)
    for (std::int64_t c = 0; c < t.num_cells(); ++c)
      for (int l = 0; l < 2; ++l)
        if (t.present(l, c, q)) t.value[static_cast<size_t>(t.index(l, q, c))] = l == 0 ? 0.05 : 0.0;
  return t;
}

// ----- statistics ------------------------------------------------------------

TEST(ClopperPearson, KnownValues) {
  // k = 0 and k = n have closed forms: high = 1 − (α/2)^(1/n), low = (α/2)^(1/n).
  const BinomialInterval zero = clopper_pearson(0, 10, 0.05);
  EXPECT_DOUBLE_EQ(zero.low, 0.0);
  EXPECT_NEAR(zero.high, 1.0 - std::pow(0.025, 0.1), 1e-12);
  const BinomialInterval all = clopper_pearson(10, 10, 0.05);
  EXPECT_NEAR(all.low, std::pow(0.025, 0.1), 1e-12);
  EXPECT_DOUBLE_EQ(all.high, 1.0);
  // k = 5 of 10 at 95 %: [0.187086, 0.812914] (R: binom.test(5, 10)).
  const BinomialInterval half = clopper_pearson(5, 10, 0.05);
  EXPECT_NEAR(half.low, 0.187086, 1e-6);
  EXPECT_NEAR(half.high, 0.812914, 1e-6);
  const BinomialInterval none = clopper_pearson(0, 0, 0.05);
  EXPECT_EQ(none.low, 0.0);
  EXPECT_EQ(none.high, 1.0);
  EXPECT_THROW(clopper_pearson(3, 2, 0.05), Error);
  EXPECT_THROW(clopper_pearson(1, 2, 0.0), Error);
}

TEST(ClopperPearson, BonferroniAndVerdicts) {
  EXPECT_NEAR(bonferroni_alpha(0.99, 50), 0.01 / 50, 1e-18);
  EXPECT_THROW(bonferroni_alpha(1.0, 5), Error);
  EXPECT_TRUE(bound_consistent(0.5, {0.4, 0.6}));
  EXPECT_FALSE(bound_consistent(0.61, {0.4, 0.6}));
  EXPECT_TRUE(exit_rate_consistent(0.01, {0.005, 0.02}));
  EXPECT_FALSE(exit_rate_consistent(0.0, {1e-5, 0.02}));
}

// ----- the verifier on a hand-made table -----------------------------------

VerifyOptions small_options(int threads) {
  VerifyOptions o;
  o.samples = 400;
  o.horizon = 100;
  o.seed = 5;
  o.threads = threads;
  o.every = 3;
  return o;
}

TEST(Verifier, InitialStatesAreEveryKthCellCentre) {
  const PolicyTable t = make_line_table(1.5, 0);
  const auto all = verification_initial_states(t, 1), some = verification_initial_states(t, 4);
  ASSERT_EQ(all.size(), 20u);
  ASSERT_EQ(some.size(), 5u);
  EXPECT_DOUBLE_EQ(some[1](0), t.centers(4, 0));
  EXPECT_THROW(verification_initial_states(t, 0), Error);
}

TEST(Verifier, ResultsDoNotDependOnTheThreadCount) {
  const PolicyTable t = make_line_table(1.5, 1);
  const VerifyResult one = verify_policy(t, small_options(1)), two = verify_policy(t, small_options(2)),
                     three = verify_policy(t, small_options(3));
  ASSERT_EQ(one.states.size(), two.states.size());
  for (const VerifyResult* r : {&two, &three}) {
    for (size_t s = 0; s < one.states.size(); ++s) {
      EXPECT_EQ(one.states[s].successes, r->states[s].successes);
      for (int k = 0; k < num_trajectory_outcomes; ++k) EXPECT_EQ(one.states[s].outcomes[k], r->states[s].outcomes[k]);
    }
    EXPECT_EQ(one.exits.steps, r->exits.steps);
    EXPECT_EQ(one.exits.exits, r->exits.exits);
    EXPECT_EQ(one.exits.max_coupled_ratio, r->exits.max_coupled_ratio);
    EXPECT_EQ(one.exits.total_steps, r->exits.total_steps);
  }
  // Another seed gives other counts.
  VerifyOptions other = small_options(2);
  other.seed = 6;
  EXPECT_NE(verify_policy(t, other).exits.total_steps, one.exits.total_steps);
}

TEST(Verifier, CountsOutcomesAndRecordsTrajectories) {
  const VerifyResult r = verify_policy(sound_line_table(), small_options(2));
  EXPECT_TRUE(r.pass);
  std::int64_t successes = 0;
  for (const auto& s : r.states) {
    std::int64_t sum = 0;
    for (auto c : s.outcomes) sum += c;
    EXPECT_EQ(sum, s.samples);
    successes += s.successes;
    EXPECT_LE(s.interval.low, s.empirical);
    EXPECT_GE(s.interval.high, s.empirical);
  }
  EXPECT_GT(successes, 0);
  ASSERT_FALSE(r.trajectories.empty());
  for (const auto& tr : r.trajectories) {
    ASSERT_GE(tr.length(), 1);
    EXPECT_EQ(static_cast<std::int64_t>(tr.x.size()), tr.length());
    EXPECT_GE(tr.layer[0], 0);
  }
  // F = 0 with A = 0.5 and cells of 0.5: |0.5 x_Δ − β| ≤ 0.5 = ε_1, so 1→1 never exits.
  EXPECT_GT(r.exits.steps[0], 0);
  EXPECT_EQ(r.exits.exits[0], 0);
  EXPECT_LE(r.exits.max_coupled_ratio[0], 1.0);
}

// Power, on the hand-made table: (a) values raised to 1 where the real system fails
// often; (b) a switch 1→2 with F = 0 is not contractive (|0.5 x_Δ − β| reaches 0.5 >
// ε_2 = 0.2), so exits occur under a holding coupling while δ_12 = 0 is claimed.
TEST(Verifier, FlagsFalseBoundsAndFalseExitRates) {
  PolicyTable raised = make_line_table(1.5, 0);
  for (auto& v : raised.value) v = 1.0;
  const VerifyResult a = verify_policy(raised, small_options(2));
  EXPECT_FALSE(a.states_pass);
  EXPECT_FALSE(a.pass);

  const PolicyTable switching = make_line_table(1.5, 1);
  const VerifyResult b = verify_policy(switching, small_options(2));
  EXPECT_GT(b.exits.exits[1], 0);
  EXPECT_FALSE(b.exit_pass[1]);
  EXPECT_GT(b.exits.coupled_exits[1], 0);
  EXPECT_FALSE(b.coupling_sound);
  EXPECT_FALSE(b.pass);
}

TEST(Verifier, RejectsBadOptions) {
  const PolicyTable t = make_line_table(1.5, 0);
  VerifyOptions o = small_options(1);
  o.samples = 0;
  EXPECT_THROW(verify_policy(t, o), Error);
  o = small_options(1);
  o.confidence = 1.0;
  EXPECT_THROW(verify_policy(t, o), Error);
}

// ----- VERIFY.h5 and the command line ----------------------------------------

// Every dataset of an HDF5 file: name → raw bytes (variable-length strings as text).
std::map<std::string, std::string> all_datasets(const std::string& path) {
  std::map<std::string, std::string> out;
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  EXPECT_GE(file, 0) << path;
  if (file < 0) return out;
  std::vector<std::string> names;
  H5Lvisit(file, H5_INDEX_NAME, H5_ITER_INC,
           [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
             static_cast<std::vector<std::string>*>(data)->emplace_back(name);
             return 0;
           },
           &names);
  for (const auto& name : names) {
    const hid_t object = H5Oopen(file, name.c_str(), H5P_DEFAULT);
    if (H5Iget_type(object) == H5I_DATASET) {
      const hid_t type = H5Dget_type(object), space = H5Dget_space(object);
      const auto points = static_cast<size_t>(H5Sget_simple_extent_npoints(space));
      std::string bytes;
      if (H5Tis_variable_str(type) > 0) {
        std::vector<char*> strings(points, nullptr);
        if (points > 0) H5Dread(object, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, strings.data());
        for (char* s : strings) bytes += std::string(s ? s : "") + '\0';
        if (points > 0) H5Dvlen_reclaim(type, space, H5P_DEFAULT, strings.data());
      } else {
        bytes.resize(points * H5Tget_size(type));
        if (points > 0) H5Dread(object, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data());
      }
      out["/" + name] = bytes;
      H5Sclose(space);
      H5Tclose(type);
    }
    H5Oclose(object);
  }
  H5Fclose(file);
  return out;
}

TEST(VerifyCommand, SameSeedGivesTheSameFileForAnyThreadCount) {
  const std::string dir = test::make_temp_dir("verify");
  write_policy_file(dir + "/policy.h5", sound_line_table());
  const auto one = test::run_mlsr("verify " + dir + "/policy.h5 -o " + dir + "/one.h5 --threads 1 --samples 300 --seed 9");
  const auto two = test::run_mlsr("verify " + dir + "/policy.h5 -o " + dir + "/two.h5 --threads 2 --samples 300 --seed 9");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  ASSERT_EQ(two.exit_code, 0) << two.err;
  auto a = all_datasets(dir + "/one.h5"), b = all_datasets(dir + "/two.h5");
  ASSERT_GT(a.size(), 30u);
  ASSERT_EQ(a.count("/settings/threads"), 1u);
  EXPECT_NE(a["/settings/threads"], b["/settings/threads"]);  // the one thing allowed to differ
  a.erase("/settings/threads");
  b.erase("/settings/threads");
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) EXPECT_EQ(bytes, b[name]) << "dataset " << name << " differs";
  // A different seed changes the measurements.
  const auto other = test::run_mlsr("verify " + dir + "/policy.h5 -o " + dir + "/other.h5 --threads 2 --samples 300 --seed 10");
  ASSERT_EQ(other.exit_code, 0) << other.err;
  EXPECT_NE(all_datasets(dir + "/other.h5")["/initial_states/successes"], a["/initial_states/successes"]);
  std::filesystem::remove_all(dir);
}

TEST(VerifyCommand, JsonAndExitCodes) {
  const std::string dir = test::make_temp_dir("verify");
  write_policy_file(dir + "/policy.h5", sound_line_table());
  const auto ok = test::run_mlsr("verify " + dir + "/policy.h5 --json --samples 200 --every 5 --threads 2");
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const auto j = nlohmann::json::parse(ok.out);  // exactly one JSON object on stdout
  for (const char* key : {"pass", "samples", "initial_states", "lower_bound", "empirical", "ci_low", "ci_high", "delta",
                          "exit_rate", "exit_ci_high"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(j["pass"].get<bool>());
  EXPECT_EQ(j["samples"].get<int>(), 200);
  EXPECT_EQ(j["initial_states"].size(), 4u);
  EXPECT_EQ(j["lower_bound"].size(), 4u);
  EXPECT_EQ(j["exit_rate"].size(), 2u);
  EXPECT_EQ(j["exit_ci_high"][0].size(), 2u);

  PolicyTable raised = make_line_table(1.5, 0);
  for (auto& v : raised.value) v = 1.0;
  write_policy_file(dir + "/raised.h5", raised);
  const auto bad = test::run_mlsr("verify " + dir + "/raised.h5 --json --samples 200 --every 5 --threads 2");
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  EXPECT_FALSE(nlohmann::json::parse(bad.out)["pass"].get<bool>());

  const auto missing = test::run_mlsr("verify " + dir + "/nothing.h5");
  EXPECT_EQ(missing.exit_code, 1);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mlsr::verify_test
