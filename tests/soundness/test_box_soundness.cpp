// Soundness of box relations (SPEC §15) on the real system, by Monte Carlo with the maximal
// coupling: the 2-D car park (two box layers, switching optimised) and the 1-D car park with
// [similarity] shape = "box" — every bound below its upper confidence limit, the exit rates
// per layer pair not significantly above δ_ij, no exit under a holding coupling. Power: the
// same policy with its box halved (too small to be invariant) is flagged: exits under a
// holding coupling.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "support/verify_checks.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

PolicyTable box_policy(const std::string& experiment, const std::string& D_line) {
  std::string text = test::read_file(test::source_path("experiments/" + experiment + ".toml"));
  const std::string key = "[similarity]\n" + D_line;
  EXPECT_NE(text.find(key), std::string::npos);
  text.replace(text.find(key), key.size(), "[similarity]\nshape = \"box\"");
  return make_policy_table(synthesize(parse_problem(text, experiment + "_box.toml")));
}

void print_exits(const std::string& name, const PolicyTable& t, const VerifyResult& r) {
  std::printf("%s: %zu states, %lld steps, %s\n", name.c_str(), r.states.size(),
              static_cast<long long>(r.exits.total_steps), r.pass ? "PASS" : "FAIL");
  const int L = t.num_layers();
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) {
      const auto k = static_cast<size_t>(i * L + j);
      std::printf("  exits %d→%d: %lld / %lld, CI low %.5f, δ = %.5f, coupled exits %lld\n", i + 1, j + 1,
                  static_cast<long long>(r.exits.exits[k]), static_cast<long long>(r.exits.steps[k]), r.exit_ci_low(i, j),
                  r.delta(i, j), static_cast<long long>(r.exits.coupled_exits[k]));
    }
}

TEST(BoxSoundness, TwoBoxLayersOnTheTwoDimensionalCarPark) {
  const PolicyTable t = box_policy("carpark2d", "D = [[1.0, 0.0], [0.0, 1.0]]");
  ASSERT_EQ(t.set.shape, RelationShape::box);
  std::printf("carpark2d box: w = (%g, %g), δ = [[%g, %g], [%g, %g]]\n", t.set.box(0), t.set.box(1), t.delta(0, 0), t.delta(0, 1),
              t.delta(1, 0), t.delta(1, 1));
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(37, 20261220, 1000));
  print_exits("carpark2d box", t, r);
  const test::InformativeBounds b = test::expect_states_pass(r, "carpark2d box");
  EXPECT_GT(b.count, 5);
  EXPECT_GT(b.max_bound, 0.4);  // the box's square output sets cost against the ellipsoid's discs (0.45 vs 0.6)
  test::expect_sound_verification(t, r, "carpark2d box");
  std::int64_t steps = 0;
  for (const auto s : r.exits.steps) steps += s;
  EXPECT_GT(steps, 10000) << "the exit counts must see the relation at work";
}

TEST(BoxSoundness, OneDimensionalCarParkWithABox) {
  const PolicyTable t = box_policy("carpark1d", "D = [[1.0]]");
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(4, 20240601, 1000));
  print_exits("carpark1d box", t, r);
  test::expect_states_pass(r, "carpark1d box");
  test::expect_sound_verification(t, r, "carpark1d box");
}

TEST(BoxSoundnessPower, ABoxTooSmallToBeInvariantIsFlagged) {
  PolicyTable t = box_policy("carpark2d", "D = [[1.0, 0.0], [0.0, 1.0]]");
  t.set = ErrorSet::box_set(t.set.box * 0.5);  // the δ's and gains were certified for the full box
  const VerifyResult r = verify_policy(t, test::soundness_verify_options(37, 20261220, 1000));
  print_exits("carpark2d box halved", t, r);
  // Exits under a holding coupling: the halved box is not invariant under M = A + Bw F.
  std::int64_t coupled_exits = 0;
  for (const auto e : r.exits.coupled_exits) coupled_exits += e;
  EXPECT_GT(coupled_exits, 100);
  EXPECT_FALSE(r.coupling_sound);
  EXPECT_FALSE(r.pass);
}

}  // namespace
}  // namespace mlsr
