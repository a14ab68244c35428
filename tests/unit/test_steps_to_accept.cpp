// Steps to acceptance (issue #28; verify/steps_statistics.hpp, the verifier, VERIFY.h5,
// `mlsr verify --json`, the plots' CDF): the statistics against a direct count on the same
// simulated runs, independence of the thread count, and the file round trip.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/steps_chart.hpp"
#include "plots/verification_data.hpp"
#include "support/test_support.hpp"
#include "verify/coupled_simulation.hpp"
#include "verify/steps_statistics.hpp"
#include "verify/verifier.hpp"
#include "verify/verify_file.hpp"

namespace mlsr::verify_test {

PolicyTable make_line_table(double noise, int switch_from_1);  // test_refined_controller.cpp

namespace {

TEST(StepsToAccept, KnownValues) {
  std::vector<std::int32_t> ten{10, 9, 8, 7, 6, 5, 4, 3, 2, 1};
  const StepsToAccept s = steps_to_accept(ten);
  EXPECT_EQ(s.count, 10);
  EXPECT_DOUBLE_EQ(s.mean, 5.5);
  EXPECT_EQ(s.quantiles[0], 1);
  EXPECT_EQ(s.p50(), 5);   // the 5th smallest of 10
  EXPECT_EQ(s.p95(), 10);  // ⌈9.5⌉ = the 10th
  EXPECT_EQ(s.quantiles[100], 10);
  EXPECT_EQ(s.quantiles[10], 1);
  EXPECT_EQ(s.quantiles[11], 2);
  std::vector<std::int32_t> none;
  const StepsToAccept e = steps_to_accept(none);
  EXPECT_EQ(e.count, 0);
  EXPECT_TRUE(std::isnan(e.mean));
  EXPECT_EQ(e.p50(), -1);
}

// The independent count: the q-th percentile as the smallest c with at least q·n/100 of the
// counts ≤ c, found by scanning c upwards (no sorting, no rank formula).
std::int32_t percentile_by_scan(const std::vector<std::int32_t>& counts, int q) {
  for (std::int32_t c = 0;; ++c) {
    std::int64_t at_most = 0;
    for (std::int32_t k : counts) at_most += k <= c ? 1 : 0;
    if (100 * at_most >= static_cast<std::int64_t>(q) * static_cast<std::int64_t>(counts.size()) && at_most > 0) return c;
  }
}

VerifyOptions options(int threads) {
  VerifyOptions o;
  o.samples = 300;
  o.horizon = 100;
  o.seed = 11;
  o.threads = threads;
  o.every = 4;
  return o;
}

TEST(StepsToAccept, VerifierMatchesADirectCountOfTheSimulatedRuns) {
  const PolicyTable t = make_line_table(1.5, 0);
  const VerifyOptions o = options(2);
  const VerifyResult r = verify_policy(t, o);
  const std::vector<Eigen::VectorXd> points = verification_initial_states(t, o.every);
  ASSERT_EQ(points.size(), r.states.size());
  CoupledSimulator simulator(t);
  ExitCounts scratch(t.num_layers());
  int states_with_runs = 0, nondegenerate = 0;
  for (size_t s = 0; s < points.size(); ++s) {
    const RunStart start = make_run_start(t, points[s]);
    std::vector<std::int32_t> accepted;
    for (std::int64_t k = 0; k < o.samples; ++k) {
      RandomEngine rng = stream_engine(o.seed, s, static_cast<std::uint64_t>(k));
      const TrajectoryResult run = simulator.run(start, o.horizon, rng, scratch);
      if (run.success()) accepted.push_back(static_cast<std::int32_t>(run.steps));
    }
    const StepsToAccept& got = r.states[s].steps;
    ASSERT_EQ(got.count, static_cast<std::int64_t>(accepted.size())) << "state " << s;
    ASSERT_EQ(got.count, r.states[s].successes);
    if (accepted.empty()) {
      EXPECT_TRUE(std::isnan(got.mean));
      continue;
    }
    ++states_with_runs;
    double sum = 0.0;
    for (std::int32_t k : accepted) sum += k;
    EXPECT_NEAR(got.mean, sum / static_cast<double>(accepted.size()), 1e-12) << "state " << s;
    EXPECT_EQ(got.p50(), percentile_by_scan(accepted, 50)) << "state " << s;
    EXPECT_EQ(got.p95(), percentile_by_scan(accepted, 95)) << "state " << s;
    EXPECT_EQ(got.quantiles[0], *std::min_element(accepted.begin(), accepted.end()));
    EXPECT_EQ(got.quantiles[100], *std::max_element(accepted.begin(), accepted.end()));
    nondegenerate += got.p95() > got.quantiles[0] ? 1 : 0;
  }
  EXPECT_GE(states_with_runs, 3);
  EXPECT_GE(nondegenerate, 2) << "degenerate distributions would not test the percentiles";
}

TEST(StepsToAccept, SameForEveryThreadCountAndReadBackFromTheFile) {
  const PolicyTable t = make_line_table(1.5, 1);
  const VerifyResult one = verify_policy(t, options(1)), three = verify_policy(t, options(3));
  for (size_t s = 0; s < one.states.size(); ++s) {
    EXPECT_EQ(one.states[s].steps.quantiles, three.states[s].steps.quantiles);
    EXPECT_EQ(one.states[s].steps.count, three.states[s].steps.count);
    if (one.states[s].steps.count > 0) {
      EXPECT_EQ(one.states[s].steps.mean, three.states[s].steps.mean);
    }
  }
  const std::string dir = test::make_temp_dir("steps");
  write_verify_file(dir + "/v.h5", t, three);
  const plots::VerificationData v = plots::read_verification_file(dir + "/v.h5");
  ASSERT_EQ(v.steps_mean.size(), one.states.size());
  for (size_t s = 0; s < one.states.size(); ++s) {
    for (int k = 0; k < steps_quantile_count; ++k)
      EXPECT_EQ(v.steps_quantiles[s * steps_quantile_count + static_cast<size_t>(k)], one.states[s].steps.quantiles[static_cast<size_t>(k)]);
    if (one.states[s].steps.count > 0) {
      EXPECT_EQ(v.steps_mean[s], one.states[s].steps.mean);
    }
  }
  // The CDF figure: one column per drawn state, the percentiles as a staircase.
  const auto figure = plots::steps_chart(v);
  ASSERT_TRUE(figure.has_value());
  ASSERT_EQ(figure->data.size(), 1u);
  EXPECT_EQ(figure->data[0].rows.size(), static_cast<size_t>(steps_quantile_count));
  EXPECT_NE(figure->script.find("with steps"), std::string::npos);
}

}  // namespace
}  // namespace mlsr::verify_test
