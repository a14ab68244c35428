#include "verify/verifier.hpp"

#include <omp.h>

#include <optional>

#include <algorithm>
#include <chrono>
#include <limits>
#include <cstdio>
#include <string>

#include "common/core/error.hpp"
#include "common/core/interruption.hpp"
#include "common/core/parallel_errors.hpp"

namespace mlsr {

VerifyOptions default_verify_options(const PolicyTable& table) {
  VerifyOptions o;
  o.samples = table.verify.samples;
  o.horizon = table.verify.horizon;
  o.seed = table.verify.seed;
  o.confidence = table.verify.confidence;
  return o;
}

std::vector<Eigen::VectorXd> verification_initial_states(const PolicyTable& table, int every) {
  if (every < 1) throw Error("--every must be ≥ 1, got " + std::to_string(every));
  if (!table.verify.initial_states.empty()) return table.verify.initial_states;
  std::vector<Eigen::VectorXd> states;
  std::int64_t k = 0;
  for (std::int64_t cell = 0; cell < table.num_cells(); ++cell) {
    if (!table.inside[static_cast<size_t>(cell)]) continue;
    if (k++ % every != 0) continue;
    states.push_back(table.cell_point(cell));
  }
  return states;
}

namespace {

void check_options(const VerifyOptions& o) {
  if (o.samples < 1 || o.samples > 2'000'000'000)
    throw Error("samples must lie in [1, 2e9], got " + std::to_string(o.samples));
  if (o.horizon < 1) throw Error("horizon must be ≥ 1, got " + std::to_string(o.horizon));
  if (!(o.confidence > 0.0 && o.confidence < 1.0))
    throw Error("confidence must lie in (0, 1), got " + std::to_string(o.confidence));
  if (o.every < 1) throw Error("every must be ≥ 1, got " + std::to_string(o.every));
  if (o.threads < 0) throw Error("threads must be ≥ 0, got " + std::to_string(o.threads));
}

// Indices of the initial states whose trajectories are recorded: spread evenly over
// the states where the controller starts (a layer applies), else over all.
std::vector<std::int64_t> recorded_indices(const std::vector<InitialStateResult>& states, int count) {
  std::vector<std::int64_t> candidates, out;
  for (size_t s = 0; s < states.size(); ++s)
    if (states[s].layer >= 0) candidates.push_back(static_cast<std::int64_t>(s));
  if (candidates.empty())
    for (size_t s = 0; s < states.size(); ++s) candidates.push_back(static_cast<std::int64_t>(s));
  const auto c = static_cast<std::int64_t>(candidates.size());
  const std::int64_t k = std::min<std::int64_t>(count, c);
  for (std::int64_t r = 0; r < k; ++r) {
    const std::int64_t at = k == 1 ? c / 2 : r * (c - 1) / (k - 1);
    if (out.empty() || out.back() != candidates[static_cast<size_t>(at)]) out.push_back(candidates[static_cast<size_t>(at)]);
  }
  return out;
}

// The steps to acceptance per initial state from the steps of this process's items
// [first_item, first_item + item_steps.size()) (items s·n + t); a distributed run first sums
// the whole table over the ranks (each item is simulated by exactly one rank; 0 = none).
void steps_per_state(const std::vector<std::int32_t>& item_steps, std::int64_t first_item, std::int64_t n,
                     Communicator* comm, std::vector<InitialStateResult>& states) {
  const auto m = static_cast<std::int64_t>(states.size());
  std::vector<std::int32_t> all;
  const std::vector<std::int32_t>* steps = &item_steps;
  if (comm) {
    if (m * n > std::numeric_limits<int>::max())
      throw Error("verify: " + std::to_string(m * n) + " trajectories are more than a distributed run can collect the steps of (2^31 − 1)");
    std::vector<std::int64_t> shifted(static_cast<size_t>(m * n), 0);  // steps + 1, 0 when not accepted
    for (size_t k = 0; k < item_steps.size(); ++k) shifted[static_cast<size_t>(first_item) + k] = item_steps[k] + 1;
    comm->sum(shifted.data(), static_cast<int>(shifted.size()));
    all.resize(shifted.size());
    for (size_t k = 0; k < shifted.size(); ++k) all[k] = static_cast<std::int32_t>(shifted[k] - 1);
    steps = &all;
    first_item = 0;
  }
  std::vector<std::int32_t> accepted;
  for (std::int64_t s = 0; s < m; ++s) {
    accepted.clear();
    for (std::int64_t t = 0; t < n; ++t) {
      const std::int64_t k = s * n + t - first_item;
      if (k < 0 || k >= static_cast<std::int64_t>(steps->size())) continue;
      if ((*steps)[static_cast<size_t>(k)] >= 0) accepted.push_back((*steps)[static_cast<size_t>(k)]);
    }
    states[static_cast<size_t>(s)].steps = steps_to_accept(accepted);
  }
}

}  // namespace

namespace {

// Over the processes: integer sums and maxima of the exit counts and outcomes, as over the threads.
void reduce_over_processes(VerifyResult& result, Communicator& comm) {
  ExitCounts& e = result.exits;
  std::vector<std::int64_t> sums;
  for (const auto* v : {&e.steps, &e.exits, &e.coupled_exits}) sums.insert(sums.end(), v->begin(), v->end());
  for (std::int64_t x : {e.total_steps, e.reduction_steps, e.reduction_exits, e.reduction_truncated_exits,
                         e.reduction_clamped, e.input_violations, e.inputs_clamped})
    sums.push_back(x);
  for (const auto& st : result.states) sums.insert(sums.end(), st.outcomes, st.outcomes + num_trajectory_outcomes);
  comm.sum(sums.data(), static_cast<int>(sums.size()));
  std::vector<double> maxima(e.max_coupled_ratio);
  maxima.push_back(e.reduction_max_ratio);
  comm.max(maxima.data(), static_cast<int>(maxima.size()));
  size_t at = 0;
  for (auto* v : {&e.steps, &e.exits, &e.coupled_exits})
    for (auto& x : *v) x = sums[at++];
  for (std::int64_t* x : {&e.total_steps, &e.reduction_steps, &e.reduction_exits, &e.reduction_truncated_exits,
                          &e.reduction_clamped, &e.input_violations, &e.inputs_clamped})
    *x = sums[at++];
  for (auto& st : result.states)
    for (int k = 0; k < num_trajectory_outcomes; ++k) st.outcomes[k] = sums[at++];
  std::copy(maxima.begin(), maxima.end() - 1, e.max_coupled_ratio.begin());
  e.reduction_max_ratio = maxima.back();
}

// Per initial state: Clopper–Pearson at Bonferroni level over all m initial states.
void judge_initial_states(VerifyResult& result, const VerifyOptions& options, std::int64_t m) {
  result.state_alpha = bonferroni_alpha(options.confidence, m);
  for (auto& st : result.states) {
    st.empirical = static_cast<double>(st.successes) / static_cast<double>(st.samples);
    st.interval = clopper_pearson(st.successes, st.samples, result.state_alpha);
    st.pass = bound_consistent(st.checked_bound, st.interval);
    result.states_pass = result.states_pass && st.pass;
  }
}

// Exit rates per (i, j) against δ_ij (Bonferroni over the L² pairs, and the reduction's);
// the soundness flags of the coupling, the reduction and the interface; the verdict.
void judge_exit_rates(VerifyResult& result, const PolicyTable& table, const VerifyOptions& options) {
  const int L = table.num_layers();
  result.reduced = table.reduction.has_value();
  result.exit_alpha = bonferroni_alpha(options.confidence, static_cast<std::int64_t>(L) * L + (result.reduced ? 1 : 0));
  result.delta = result.reduced ? table.reduction->grid_delta : table.delta;
  result.exit_rate = Eigen::MatrixXd::Zero(L, L);
  result.exit_ci_low = Eigen::MatrixXd::Zero(L, L);
  result.exit_ci_high = Eigen::MatrixXd::Ones(L, L);
  result.exit_pass.assign(static_cast<size_t>(L * L), 1);
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) {
      const auto k = static_cast<size_t>(i * L + j);
      const std::int64_t steps = result.exits.steps[k], exits = result.exits.exits[k];
      const BinomialInterval ci = clopper_pearson(exits, steps, result.exit_alpha);
      result.exit_rate(i, j) = steps > 0 ? static_cast<double>(exits) / static_cast<double>(steps) : 0.0;
      result.exit_ci_low(i, j) = ci.low;
      result.exit_ci_high(i, j) = ci.high;
      const bool ok = exit_rate_consistent(result.delta(i, j), ci);
      result.exit_pass[k] = ok;
      result.exits_pass = result.exits_pass && ok;
      // A pair with δ_ij = 1 (no relation found) promises nothing, so its exits are no failure.
      if (result.exits.coupled_exits[k] > 0 && result.delta(i, j) < 1.0) result.coupling_sound = false;
    }
  if (result.reduced) {
    const ExitCounts& e = result.exits;
    result.reduction_delta = table.reduction->relation.delta;
    const BinomialInterval ci = clopper_pearson(e.reduction_exits, e.reduction_steps, result.exit_alpha);
    result.reduction_exit_rate =
        e.reduction_steps > 0 ? static_cast<double>(e.reduction_exits) / static_cast<double>(e.reduction_steps) : 0.0;
    result.reduction_ci_low = ci.low;
    result.reduction_ci_high = ci.high;
    result.reduction_exit_pass = exit_rate_consistent(result.reduction_delta, ci);
    result.reduction_sound = e.reduction_truncated_exits == 0 && e.reduction_clamped == 0;
  }
  result.inputs_sound = result.exits.input_violations == 0;  // the interface kept u in U (SPEC §15)
  result.pass = result.states_pass && result.exits_pass && result.coupling_sound && result.reduction_exit_pass &&
                result.reduction_sound && result.inputs_sound;
}

// Recorded trajectories: the same streams as in the run, replayed serially.
void record_trajectories(VerifyResult& result, const PolicyTable& table, const std::vector<RunStart>& starts,
                         const VerifyOptions& options) {
  const int L = table.num_layers();
  const std::int64_t n = options.samples;
  CoupledSimulator simulator(table);
  ExitCounts scratch(L);
  for (const std::int64_t s : recorded_indices(result.states, options.recorded_states))
    for (std::int64_t t = 0; t < std::min<std::int64_t>(options.recorded_trajectories, n); ++t) {
      RandomEngine rng = stream_engine(options.seed, static_cast<std::uint64_t>(s), static_cast<std::uint64_t>(t));
      TrajectoryRecord record;
      simulator.run(starts[static_cast<size_t>(s)], options.horizon, rng, scratch, &record);
      result.trajectories.push_back(std::move(record));
      result.trajectory_state.push_back(s);
    }
}

}  // namespace

VerifyResult verify_policy(const PolicyTable& table, const VerifyOptions& options) {
  check_options(options);
  const auto started = std::chrono::steady_clock::now();
  VerifyResult result;
  result.options = options;
  const int L = table.num_layers();
  const std::vector<Eigen::VectorXd> points = verification_initial_states(table, options.every);
  if (points.empty()) throw Error("no initial states to verify (no cell of the grid lies inside X)");
  result.checked_horizon = table.horizon > 0 && options.horizon >= table.horizon ? table.horizon : 0;
  std::vector<RunStart> starts;
  for (const auto& x0 : points) {
    starts.push_back(make_run_start(table, x0));
    InitialStateResult s;
    s.x0 = x0;
    s.cell = starts.back().decision.cell;
    s.layer = starts.back().decision.layer;
    s.dfa_state = starts.back().decision.dfa_state;
    s.lower_bound = starts.back().decision.lower_bound;
    s.horizon_bound = starts.back().decision.horizon_bound;
    s.checked_bound = result.checked_horizon > 0 ? s.horizon_bound : s.lower_bound;
    s.samples = options.samples;
    result.states.push_back(s);
  }
  const auto m = static_cast<std::int64_t>(starts.size());
  const std::int64_t n = options.samples, total = m * n;
  // This process's share of the (initial state, trajectory) items (all in a single-process
  // run): each item has its own random stream, so the split does not change any outcome.
  Communicator* comm = options.communicator;
  const std::int64_t first_item = comm ? total * comm->rank() / comm->size() : 0;
  const std::int64_t end_item = comm ? total * (comm->rank() + 1) / comm->size() : total;

  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  result.threads = threads;
  std::vector<ExitCounts> thread_counts(static_cast<size_t>(threads), ExitCounts(L));
  std::vector<std::vector<std::int64_t>> thread_outcomes(
      static_cast<size_t>(threads), std::vector<std::int64_t>(static_cast<size_t>(m * num_trajectory_outcomes), 0));
  // Steps of each of this process's trajectories until acceptance (−1: not accepted).
  std::vector<std::int32_t> item_steps(static_cast<size_t>(end_item - first_item), -1);
  ParallelErrors errors;

#pragma omp parallel num_threads(threads)
  {
    const int tid = omp_get_thread_num();
    std::optional<CoupledSimulator> simulator;
    errors.capture([&] { simulator.emplace(table); });
    ExitCounts& counts = thread_counts[static_cast<size_t>(tid)];
    std::int64_t* outcomes = thread_outcomes[static_cast<size_t>(tid)].data();
#pragma omp for schedule(dynamic, 256)
    for (std::int64_t item = first_item; item < end_item; ++item) {
      if (errors.failed()) continue;
      errors.capture([&] {
        check_interruption();  // between trajectories (only the installing thread asks)
        const std::int64_t s = item / n, t = item % n;
        RandomEngine rng = stream_engine(options.seed, static_cast<std::uint64_t>(s), static_cast<std::uint64_t>(t));
        const TrajectoryResult r = simulator->run(starts[static_cast<size_t>(s)], options.horizon, rng, counts);
        ++outcomes[s * num_trajectory_outcomes + static_cast<int>(r.outcome)];
        if (r.success()) item_steps[static_cast<size_t>(item - first_item)] = static_cast<std::int32_t>(r.steps);
      });
    }
  }
  errors.rethrow();

  // Reduce (integer sums and maxima: independent of the thread count and order).
  result.exits = ExitCounts(L);
  for (const auto& c : thread_counts) result.exits.add(c);
  for (std::int64_t s = 0; s < m; ++s) {
    InitialStateResult& st = result.states[static_cast<size_t>(s)];
    for (const auto& o : thread_outcomes)
      for (int k = 0; k < num_trajectory_outcomes; ++k) st.outcomes[k] += o[static_cast<size_t>(s * num_trajectory_outcomes + k)];
  }
  if (comm) reduce_over_processes(result, *comm);
  for (auto& st : result.states) st.successes = st.outcomes[static_cast<int>(TrajectoryOutcome::accepted)];
  steps_per_state(item_steps, first_item, n, comm, result.states);

  judge_initial_states(result, options, m);

  judge_exit_rates(result, table, options);

  record_trajectories(result, table, starts, options);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  if (options.progress)
    std::fprintf(stderr, "mlsr verify: %lld initial states × %lld samples, %lld coupled steps, %d threads, %.2f s\n",
                 static_cast<long long>(m), static_cast<long long>(n), static_cast<long long>(result.exits.total_steps),
                 threads, result.seconds);
  return result;
}

}  // namespace mlsr
