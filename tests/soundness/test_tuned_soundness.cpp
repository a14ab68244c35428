// Soundness of a tuned policy (SPEC §13, §8): the layer search's winner on the car
// park ([layers_auto], count 2) is verified by Monte Carlo on the real system with the
// maximal coupling: every bound lies below the Clopper–Pearson upper limit (Bonferroni
// over the initial states), exit rates are not significantly above δ_ij, and the check
// is informative (at least five initial states with a bound ≥ 0.2); and the same for a box
// relation with the optimised interface on experiments/unstable1d.toml.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/search/layer_search.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

TEST(TunedSoundness, CarparkWinnerPassesTheVerifier) {
  const Problem problem = load_problem(test::source_path("experiments/carpark1d_auto.toml"));
  const LayerSearchResult search = search_layers(problem);
  const PolicyTable t = make_policy_table(search.synthesis);
  VerifyOptions o;
  o.samples = 1000;
  o.every = 4;
  o.seed = 20261215;
  o.horizon = 1000;
  o.confidence = 0.99;
  o.threads = 2;
  const VerifyResult r = verify_policy(t, o);
  int informative = 0;
  for (const auto& s : r.states) {
    informative += s.lower_bound >= 0.2;
    EXPECT_TRUE(s.pass) << "x0 = " << s.x0(0) << ": bound " << s.lower_bound << " > upper confidence limit "
                        << s.interval.high << " (empirical " << s.empirical << ")";
  }
  std::printf("tuned car park ε = (%.6f, %.6f): %zu states × %lld samples, %d with bound ≥ 0.2, %.2f s: %s\n",
              t.epsilon(0), t.epsilon(1), r.states.size(), static_cast<long long>(o.samples), informative, r.seconds,
              r.pass ? "PASS" : "FAIL");
  EXPECT_GE(informative, 5) << "the check must not be vacuous";
  test::expect_sound_verification(t, r, "tuned carpark1d");
}

// The same for a box relation with the optimised interface (SPEC §15): the search's winner on
// experiments/unstable1d.toml with [layers_auto] (count 2; an open-loop unstable system, where
// u = û + K_ij (x − x̂) is what gives δ = 0). Its bounds at the file's five initial states lie
// below the upper confidence limits, no applied input leaves U while a relation holds, and the
// check is informative (a bound ≥ 0.9 somewhere).
TEST(TunedSoundness, BoxInterfaceWinnerPassesTheVerifier) {
  std::string text = test::read_file(test::source_path("experiments/unstable1d.toml"));
  const std::string layers = "[[layers]]\nepsilon = 0.05\n";
  ASSERT_NE(text.find(layers), std::string::npos);
  text.replace(text.find(layers), layers.size(), "[layers_auto]\ncount = 2\nbudget_seconds = 20\n");
  const LayerSearchResult search = search_layers(parse_problem(text, "unstable1d_auto.toml"));
  const PolicyTable t = make_policy_table(search.synthesis);
  ASSERT_EQ(t.num_layers(), 2);
  VerifyOptions o = default_verify_options(t);
  o.samples = 1000;
  // The bound is of the unbounded "safe U goal"; the tuned fine layer (ε_2 ≈ 0.005) walks slowly
  // (p95 ≈ 170 steps to accept), so the file's horizon 200 would count late successes as failures
  // (measured 0.87 at 200 steps, 1.000 at 2000).
  o.horizon = 2000;
  o.seed = 20261222;
  o.confidence = 0.99;
  o.threads = 2;
  const VerifyResult r = verify_policy(t, o);
  double best = 0.0;
  for (const auto& s : r.states) {
    best = std::max(best, s.lower_bound);
    EXPECT_TRUE(s.pass) << "x0 = " << s.x0(0) << ": bound " << s.lower_bound << " > upper confidence limit "
                        << s.interval.high << " (empirical " << s.empirical << ")";
  }
  std::printf("tuned unstable1d (box, optimised K) ε = (%.6f, %.6f): %zu states × %lld samples, best bound %.6f, "
              "%.2f s: %s\n", t.epsilon(0), t.epsilon(1), r.states.size(), static_cast<long long>(o.samples), best,
              r.seconds, r.pass ? "PASS" : "FAIL");
  EXPECT_GE(best, 0.9) << "the check must not be vacuous";
  EXPECT_TRUE(r.inputs_sound);
  EXPECT_EQ(r.exits.input_violations, 0);
  test::expect_sound_verification(t, r, "tuned unstable1d box interface");
}

}  // namespace
}  // namespace mlsr
