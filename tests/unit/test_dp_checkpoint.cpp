// synth/dp/dp_checkpoint.hpp and synth/pipeline/dp_checkpoint_file.hpp: a DP resumed from any
// of its checkpoints (every phase-1 boundary, and the end of phase 1) ends with the
// uninterrupted run's result bit for bit; a state survives its file; the file refuses another
// run's identity. (The command line's kill-and-rerun tests: tests/python/test_checkpoint.py,
// tests/slow/test_kill_4d.cpp.)
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "common/core/error.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/dp_checkpoint_file.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void expect_same_result(const RobustDpResult& a, const RobustDpResult& b, const std::string& what) {
  EXPECT_TRUE(same_bits(a.value, b.value)) << what;
  EXPECT_TRUE(same_bits(a.input, b.input)) << what;
  EXPECT_TRUE(same_bits(a.next_layer, b.next_layer)) << what;
  EXPECT_TRUE(same_bits(a.upper_value, b.upper_value)) << what;
  EXPECT_EQ(a.iterations, b.iterations) << what;
  EXPECT_EQ(a.upper_iterations, b.upper_iterations) << what;
  EXPECT_EQ(a.evaluation_iterations, b.evaluation_iterations) << what;
  EXPECT_EQ(a.policy_steps_accepted, b.policy_steps_accepted) << what;
  EXPECT_EQ(a.policy_sweeps, b.policy_sweeps) << what;
  EXPECT_EQ(a.extrapolations_accepted, b.extrapolations_accepted) << what;
  EXPECT_EQ(a.extrapolations_rejected, b.extrapolations_rejected) << what;
  EXPECT_EQ(a.certified, b.certified) << what;
  EXPECT_EQ(a.converged, b.converged) << what;
  EXPECT_EQ(std::memcmp(&a.residual, &b.residual, sizeof(double)), 0) << what;
  EXPECT_EQ(std::memcmp(&a.gap, &b.gap, sizeof(double)), 0) << what;
}

struct Recorded {
  Synthesis s;
  RobustDpSettings settings;
  RobustDpResult plain;
  std::vector<DpCheckpointState> states;
};

// The car park (policy steps, extrapolation, the interval check after a policy step): the DP
// with a checkpoint at every boundary, recorded.
const Recorded& recorded() {
  static const Recorded r = [] {
    Recorded k;
    k.s = synthesize(load_problem(test::source_path("experiments/carpark1d.toml")));
    k.settings.tolerance = k.s.grid_problem.synthesis_tolerance;
    k.plain = solve_robust_dp(k.s, k.s.layers, k.settings);
    DpCheckpoint hooks;
    hooks.due = [] { return true; };
    hooks.write = [&k](const DpCheckpointState& c) { k.states.push_back(c); };
    RobustDpSettings with = k.settings;
    with.checkpoint = &hooks;
    const RobustDpResult checkpointed = solve_robust_dp(k.s, k.s.layers, with);
    expect_same_result(k.plain, checkpointed, "writing checkpoints changes nothing");
    return k;
  }();
  return r;
}

TEST(DpCheckpoint, EveryCheckpointResumesToTheSameResult) {
  const Recorded& r = recorded();
  ASSERT_GT(r.plain.policy_steps_accepted, 0) << "the test needs policy steps";
  ASSERT_GT(r.plain.upper_iterations, 1);
  ASSERT_GT(r.states.size(), 10u);  // 16: most of the 96 sweeps are the policy steps' products
  EXPECT_EQ(r.states.back().phase, DpCheckpointPhase::after_value_iteration);
  EXPECT_TRUE(r.states.back().ended_by_policy_step);
  for (const DpCheckpointState& c : r.states) {
    DpCheckpoint hooks;
    DpCheckpointState taken = c;  // the solver takes the arrays
    hooks.resume = &taken;
    RobustDpSettings with = r.settings;
    with.checkpoint = &hooks;
    expect_same_result(r.plain, solve_robust_dp(r.s, r.s.layers, with),
                       "resumed from sweep " + std::to_string(c.iterations) + ", phase " +
                           std::to_string(static_cast<int>(c.phase)));
  }
}

TEST(DpCheckpoint, AStateOfTheWrongSizeIsRefused) {
  const Recorded& r = recorded();
  DpCheckpointState c = r.states[3];
  c.V.pop_back();
  DpCheckpoint hooks;
  hooks.resume = &c;
  RobustDpSettings with = r.settings;
  with.checkpoint = &hooks;
  EXPECT_THROW(solve_robust_dp(r.s, r.s.layers, with), Error);
}

TEST(DpCheckpoint, TheFileHoldsTheStateAndRefusesAnotherIdentity) {
  const Recorded& r = recorded();
  const std::string dir = test::make_temp_dir("dp_checkpoint") + "/ck";
  const CheckpointIdentity id = checkpoint_identity(r.s, r.settings);
  EXPECT_FALSE(read_dp_checkpoint(dir, id).has_value());  // no folder: a fresh start
  const DpCheckpointState& c = r.states.back();
  write_dp_checkpoint(dir, id, c);
  const auto back = read_dp_checkpoint(dir, id);
  ASSERT_TRUE(back.has_value());
  EXPECT_TRUE(same_bits(back->V, c.V) && same_bits(back->saved_V, c.saved_V) &&
              same_bits(back->choice_input, c.choice_input) && same_bits(back->difference, c.difference) &&
              same_bits(back->ratios, c.ratios) && same_bits(back->run, c.run));
  EXPECT_EQ(back->iterations, c.iterations);
  EXPECT_EQ(back->phase, c.phase);
  EXPECT_EQ(std::memcmp(&back->step_margin, &c.step_margin, sizeof(double)), 0);

  CheckpointIdentity other = id;
  other.mlsr_version += "x";
  EXPECT_THROW(read_dp_checkpoint(dir, other), Error);
  other = id;
  other.problem_text += "#";
  EXPECT_THROW(read_dp_checkpoint(dir, other), Error);
  RobustDpSettings tighter = r.settings;
  tighter.tolerance *= 0.5;
  try {
    read_dp_checkpoint(dir, checkpoint_identity(r.s, tighter));
    ADD_FAILURE() << "another tolerance was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tolerance="), std::string::npos) << e.what();
  }
  remove_checkpoint(dir);
  EXPECT_FALSE(read_dp_checkpoint(dir, id).has_value());
}

// The identity's problem text leaves out the leading comment lines only: the header of a problem
// the layer search wrote names the search's seconds, which differ in the rerun of a run killed in
// its final synthesis (tests/mpi/test_distributed_layers_auto.cpp). A comment further down, or
// any other change, is another problem still.
TEST(DpCheckpoint, TheProblemIdentityLeavesOutOnlyTheLeadingComments) {
  const Recorded& r = recorded();
  Synthesis s = r.s;
  const std::string text = s.problem.source_text;
  ASSERT_NE(text.find("\nname = "), std::string::npos);
  auto identity_of = [&s](const std::string& t) {
    s.problem.source_text = t;
    return checkpoint_identity(s, recorded().settings).problem_text;
  };
  const std::string plain = text.substr(text.find("\nname = ") + 1);  // the experiment without its header
  EXPECT_EQ(identity_of(plain), plain);
  EXPECT_EQ(identity_of(text), plain);
  EXPECT_EQ(identity_of("# searched in 0.97 s\n\n  # another\n" + plain), plain);
  EXPECT_EQ(identity_of("# searched in 1.02 s\n" + plain), plain);
  const std::string later = plain + "# a comment after the first key\n";
  EXPECT_EQ(identity_of(later), later);
  EXPECT_EQ(identity_of("# only comments\n"), "");
}

}  // namespace
}  // namespace mlsr
