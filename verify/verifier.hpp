// The Monte-Carlo verifier (SPEC §8): does the real system under the refined controller
// satisfy the specification at least as often as the policy file promises?
//
// Input: a PolicyTable and VerifyOptions. For each initial state x0 (state frame: the
// problem's verify.initial_states, or every `every`-th cell centre inside X) it runs
// `samples` trajectories of M̂‖M (coupled_simulation.hpp) of at most `horizon` steps
// and counts the successes (the DFA accepts from the REAL outputs; undecided = failure).
// Trajectory t of initial state s uses its own engine stream_engine(seed, s, t), and all
// results are integer counts (or maxima), so the output is identical for every thread
// count. OpenMP over trajectories; the hot loop allocates nothing.
//
// With a /reduction group the FULL model is simulated (coupled_simulation.hpp) and R_r's
// exit rate is checked against δ_r as well.
// Output (VerifyResult): per x0 the lower bound (initial_decision, SPEC §6) and the bound within
// the file's horizon H (synth/dp/horizon_bound.hpp), successes, empirical frequency, a
// Clopper–Pearson interval at Bonferroni level over all initial states, and pass iff the
// checked bound ≤ ci_high — the bound within H when the runs are at least H steps long (a run
// undecided at its horizon counts as a failure, so only a bound within that horizon can be
// checked; the bound on "eventually" can exceed every finite run's frequency), else the bound;
// per (i, j) the exit counts, the exit rate and its Clopper–Pearson interval (Bonferroni over
// the L² pairs), pass iff ci_low ≤ δ_ij; the number of exits under a holding coupling (must be
// 0 where δ_ij < 1: a pair with δ_ij = 1 certifies nothing). Overall pass iff all of these.
// Per x0 also the steps to acceptance of the accepted runs (mean, percentiles; integer
// counts per trajectory, so also independent of the thread and process count).
// A few trajectories are recorded in full for plots (same streams as in the run).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "common/core/communicator.hpp"
#include "common/files/policy_table.hpp"
#include "verify/coupled_simulation.hpp"
#include "verify/statistics.hpp"
#include "verify/steps_statistics.hpp"

namespace mlsr {

struct VerifyOptions {
  std::int64_t samples = 2000;
  std::int64_t horizon = 1000;
  std::uint64_t seed = 1;
  double confidence = 0.99;
  int every = 1;                       // cell centres: every K-th inside cell (ignored for explicit states)
  int threads = 0;                     // 0: OpenMP default
  int recorded_states = 4;             // initial states with recorded trajectories (spread evenly)
  int recorded_trajectories = 3;       // per recorded initial state
  bool progress = false;               // a summary line on stderr
  // Distributed (docs/distributed.md; not owned): rank r simulates the items
  // [T·r/R, T·(r+1)/R) of the T = states × samples (state, trajectory) pairs and the counts
  // are summed (maxima: max) over the ranks, so every rank's result is the single-process
  // one (each pair has its own random stream).
  Communicator* communicator = nullptr;
};

// The policy file's verify settings as options.
VerifyOptions default_verify_options(const PolicyTable& table);

// The initial states to check (state frame).
std::vector<Eigen::VectorXd> verification_initial_states(const PolicyTable& table, int every);

struct InitialStateResult {
  Eigen::VectorXd x0;  // state frame
  std::int64_t cell = -1;
  int layer = -1, dfa_state = -1;  // initial decision (-1: none)
  double lower_bound = 0.0;
  // The bound within the policy file's horizon (InitialDecision::horizon_bound), and the one the
  // runs are judged against: that one when these runs are at least that long (they can only
  // count successes within their horizon), else lower_bound (older files, shorter runs).
  double horizon_bound = 0.0, checked_bound = 0.0;
  std::int64_t samples = 0, successes = 0;
  std::int64_t outcomes[num_trajectory_outcomes] = {0, 0, 0, 0, 0};  // by TrajectoryOutcome
  double empirical = 0.0;
  BinomialInterval interval;
  bool pass = true;
  StepsToAccept steps;  // steps until the DFA accepted, over the accepted runs (steps_statistics.hpp)
};

struct VerifyResult {
  VerifyOptions options;
  int threads = 1;  // actually used
  double state_alpha = 0.0, exit_alpha = 0.0;  // per-test α after Bonferroni
  std::vector<InitialStateResult> states;
  ExitCounts exits;
  Eigen::MatrixXd delta, exit_rate, exit_ci_low, exit_ci_high;  // L×L
  std::vector<std::uint8_t> exit_pass;                          // L×L
  // The horizon of checked_bound: the policy file's (table.horizon ≤ options.horizon), or 0 when
  // the runs are judged against the bound on "eventually".
  std::int64_t checked_horizon = 0;
  bool states_pass = true, exits_pass = true, coupling_sound = true, pass = true;
  // Policies with /reduction: the exit rate of R_r against δ_r (same Bonferroni family as
  // the pairs, L² + 1 tests), and soundness of the reduction: no exit with the truncated
  // noise inside G and no clamped input while both relations held. delta above is then
  // the grid layers' own δ_ij (the DP used δ_ij + δ_r).
  bool reduced = false;
  double reduction_delta = 0.0, reduction_exit_rate = 0.0, reduction_ci_low = 0.0, reduction_ci_high = 1.0;
  bool reduction_exit_pass = true, reduction_sound = true;
  // The interface (SPEC §15): no applied input left U while its relation held (exits.input_violations).
  bool inputs_sound = true;
  std::vector<TrajectoryRecord> trajectories;
  std::vector<std::int64_t> trajectory_state;  // index into states, per recorded trajectory
  double seconds = 0.0;
};

// Throws Error for invalid options (samples < 1, horizon < 1, every < 1, confidence ∉ (0,1)).
VerifyResult verify_policy(const PolicyTable& table, const VerifyOptions& options);

}  // namespace mlsr
