// Soundness of the car-park guarantees (SPEC §8, §9): the four 1-D car-park problems of
// experiments/ (carpark1d, its fixed-switching variant and its two single layers) are each
// synthesised in-process and its policy verified by Monte Carlo on the real system
// with the maximal coupling, with 2,000 samples on every 4th cell centre: every bound
// lies below the Clopper–Pearson upper limit (Bonferroni over the initial states), the
// measured exit rates are not significantly above δ_ij, and no exit ever happens under
// a holding coupling. Power: policies whose claims are false are flagged.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <string>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

VerifyOptions ci_options() {
  VerifyOptions o;
  o.samples = 2000;
  o.every = 4;
  o.seed = 20240601;
  o.horizon = 1000;
  o.confidence = 0.99;
  o.threads = 2;
  return o;
}

void print_summary(const std::string& name, const PolicyTable& t, const VerifyResult& r) {
  double max_bound = 0.0, min_margin = 1.0;
  for (const auto& s : r.states) {
    max_bound = std::max(max_bound, s.lower_bound);
    min_margin = std::min(min_margin, s.interval.high - s.lower_bound);
  }
  std::printf("%s: %zu states × %lld samples, %lld steps, %.2f s: %s (max bound %.4f, min ci_high − bound %.4f)\n",
              name.c_str(), r.states.size(), static_cast<long long>(r.options.samples),
              static_cast<long long>(r.exits.total_steps), r.seconds, r.pass ? "PASS" : "FAIL", max_bound, min_margin);
  const int L = t.num_layers();
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) {
      const auto k = static_cast<size_t>(i * L + j);
      std::printf("  exits %d→%d: %lld / %lld = %.5f, CI [%.5f, %.5f], δ = %.5f, coupled exits %lld, max ratio %.4f\n",
                  i + 1, j + 1, static_cast<long long>(r.exits.exits[k]), static_cast<long long>(r.exits.steps[k]),
                  r.exit_rate(i, j), r.exit_ci_low(i, j), r.exit_ci_high(i, j), r.delta(i, j),
                  static_cast<long long>(r.exits.coupled_exits[k]), r.exits.max_coupled_ratio[k]);
    }
  for (const auto& s : r.states)
    if (!s.pass)
      std::printf("  VIOLATED at x0 = %.3f: bound %.6f > ci_high %.6f (empirical %.6f)\n", s.x0(0), s.lower_bound,
                  s.interval.high, s.empirical);
}

PolicyTable synthesize_file(const std::string& relative) {
  return make_policy_table(synthesize(load_problem(test::source_path(relative))));
}

class CarparkSoundness : public ::testing::TestWithParam<const char*> {};

TEST_P(CarparkSoundness, BoundsAndExitRatesHoldOnTheRealSystem) {
  const std::string file = std::string("experiments/") + GetParam() + ".toml";
  const auto started = std::chrono::steady_clock::now();
  const PolicyTable t = synthesize_file(file);
  const VerifyResult r = verify_policy(t, ci_options());
  print_summary(GetParam(), t, r);
  std::printf("  synthesis + verification: %.2f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
  EXPECT_EQ(r.states.size(), 50u);
  double max_bound = 0.0;
  for (const auto& s : r.states) {
    max_bound = std::max(max_bound, s.lower_bound);
    EXPECT_TRUE(s.pass) << "x0 = " << s.x0(0) << ": bound " << s.lower_bound << " > upper confidence limit "
                        << s.interval.high << " (empirical " << s.empirical << ")";
  }
  EXPECT_GT(max_bound, 0.5) << "the check must not be vacuous";
  test::expect_sound_verification(t, r, GetParam());
}

INSTANTIATE_TEST_SUITE_P(Experiments, CarparkSoundness,
                         ::testing::Values("carpark1d_layer1", "carpark1d_layer2", "carpark1d_fixed", "carpark1d"));

// Power (1): layer 2 alone (ε = 0.1984) with δ_22 overridden to 0, though the coupling
// fails with probability up to ≈ 0.012 per step: the exit check flags it.
TEST(CarparkSoundnessPower, FalseDeltaIsFlagged) {
  std::string text = test::read_file(test::source_path("experiments/carpark1d_layer2.toml"));
  const std::string key = "[similarity]\nD = [[1.0]]";
  ASSERT_NE(text.find(key), std::string::npos);
  text.replace(text.find(key), key.size(), key + "\ndelta = [[0.0]]");
  const PolicyTable t = make_policy_table(synthesize(parse_problem(text, "carpark1d_layer2_false_delta.toml")));
  ASSERT_EQ(t.delta(0, 0), 0.0);
  const VerifyResult r = verify_policy(t, ci_options());
  print_summary("carpark1d_layer2 with δ_22 := 0", t, r);
  EXPECT_GT(r.exits.exits[0], 0);
  EXPECT_FALSE(r.exits_pass);
  EXPECT_TRUE(r.coupling_sound);  // F is the computed one: the coupling itself is fine
  EXPECT_FALSE(r.pass);
}

// Power (2): the optimised bi-layered policy with its value tables (on "eventually" and within
// the horizon, which the runs are judged against) raised to 1: the bounds are flagged wherever
// the real system fails noticeably.
TEST(CarparkSoundnessPower, RaisedValuesAreFlagged) {
  PolicyTable t = synthesize_file("experiments/carpark1d.toml");
  ASSERT_GT(t.horizon, 0);
  for (auto& v : t.value) v = 1.0;
  for (auto& v : t.horizon_value) v = 1.0;
  const VerifyResult r = verify_policy(t, ci_options());
  int violated = 0;
  for (const auto& s : r.states) violated += !s.pass;
  std::printf("raised value table: %d of %zu initial states flagged\n", violated, r.states.size());
  EXPECT_GT(violated, 10);
  EXPECT_FALSE(r.states_pass);
  EXPECT_FALSE(r.pass);
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

// The progress-optimised policy ([synthesis] progress_slack, docs/solver.md): its stored bound
// is the re-evaluated value of the policy it stores, so the real system under that policy
// must meet it. carpark1d is where the optimisation changes most (234 → 95 steps from x0).
TEST(CarparkSoundness, ProgressOptimisedPolicyMeetsItsReEvaluatedBound) {
  Problem p = load_problem(test::source_path("experiments/carpark1d.toml"));
  p.progress_slack = 1e-6;
  const Synthesis s = synthesize(p);
  const PolicyTable t = make_policy_table(s);
  ASSERT_FALSE(t.expected_steps.empty()) << "the optimisation did not run";
  const PolicyTable plain = make_policy_table(synthesize(load_problem(test::source_path("experiments/carpark1d.toml"))));
  ASSERT_NE(t.input, plain.input) << "the optimisation changed nothing: the check would not test it";
  const VerifyResult r = verify_policy(t, ci_options());
  print_summary("carpark1d, progress_slack 1e-6", t, r);
  double max_bound = 0.0;
  for (const auto& st : r.states) {
    max_bound = std::max(max_bound, st.lower_bound);
    EXPECT_TRUE(st.pass) << "x0 = " << st.x0(0) << ": bound " << st.lower_bound << " > upper confidence limit "
                         << st.interval.high;
  }
  EXPECT_GT(max_bound, 0.5);
  test::expect_sound_verification(t, r, "carpark1d progress");
}

}  // namespace
}  // namespace mlsr
