// Soundness of a tuned policy (SPEC §13, §8): the layer search's winner on the car
// park ([layers_auto], count 2) is verified by Monte Carlo on the real system with the
// maximal coupling: every bound lies below the Clopper–Pearson upper limit (Bonferroni
// over the initial states), exit rates are not significantly above δ_ij, and the check
// is informative (at least five initial states with a bound ≥ 0.2).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/layer_search.hpp"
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

}  // namespace
}  // namespace mlsr
