#include "verify/verify_file.hpp"

#include <algorithm>
#include <limits>

#include "common/files/hdf5_io.hpp"
#include "mlsr/version.hpp"

namespace mlsr {

namespace {

std::vector<double> as_doubles(const std::vector<std::int64_t>& v) { return {v.begin(), v.end()}; }

// The groups, in the order they are written (the file's layout).
// /initial_states: per initial state its start, bound, counts, interval and steps.
void write_initial_states(Hdf5Writer& w, const PolicyTable& table, const VerifyResult& r) {
  const auto m = static_cast<std::int64_t>(r.states.size());
  const int n = table.state_dim();
  Eigen::MatrixXd x0(m, n);
  std::vector<std::int32_t> cell, layer, dfa_state, successes, samples, outcomes;
  std::vector<double> bound, horizon_bound, checked_bound, empirical, low, high;
  std::vector<std::uint8_t> pass;
  std::vector<double> steps_summary;  // m × 3: mean, p50, p95 (NaN: no accepted run)
  std::vector<std::int32_t> steps_quantiles;  // m × 101
  for (std::int64_t s = 0; s < m; ++s) {
    const InitialStateResult& st = r.states[static_cast<size_t>(s)];
    const double nan = std::numeric_limits<double>::quiet_NaN();
    steps_summary.insert(steps_summary.end(),
                         {st.steps.mean, st.steps.count > 0 ? static_cast<double>(st.steps.p50()) : nan,
                          st.steps.count > 0 ? static_cast<double>(st.steps.p95()) : nan});
    steps_quantiles.insert(steps_quantiles.end(), st.steps.quantiles.begin(), st.steps.quantiles.end());
    x0.row(s) = st.x0.transpose();
    cell.push_back(static_cast<std::int32_t>(st.cell));
    layer.push_back(st.layer);
    dfa_state.push_back(st.dfa_state);
    successes.push_back(static_cast<std::int32_t>(st.successes));
    samples.push_back(static_cast<std::int32_t>(st.samples));
    for (int k = 0; k < num_trajectory_outcomes; ++k) outcomes.push_back(static_cast<std::int32_t>(st.outcomes[k]));
    bound.push_back(st.lower_bound);
    horizon_bound.push_back(st.horizon_bound);
    checked_bound.push_back(st.checked_bound);
    empirical.push_back(st.empirical);
    low.push_back(st.interval.low);
    high.push_back(st.interval.high);
    pass.push_back(st.pass);
  }
  w.matrix("/initial_states/x0", x0);
  w.array("/initial_states/cell", cell, {m});
  w.array("/initial_states/layer", layer, {m});
  w.array("/initial_states/dfa_state", dfa_state, {m});
  w.array("/initial_states/lower_bound", bound, {m});
  w.array("/initial_states/horizon_bound", horizon_bound, {m});
  w.array("/initial_states/checked_bound", checked_bound, {m});
  w.array("/initial_states/successes", successes, {m});
  w.array("/initial_states/samples", samples, {m});
  w.array("/initial_states/empirical", empirical, {m});
  w.array("/initial_states/ci_low", low, {m});
  w.array("/initial_states/ci_high", high, {m});
  w.array("/initial_states/pass", pass, {m});
  w.array("/initial_states/outcomes", outcomes, {m, num_trajectory_outcomes});
  w.array("/initial_states/steps_to_accept", steps_summary, {m, 3});
  w.array("/initial_states/steps_quantiles", steps_quantiles, {m, steps_quantile_count});
  std::vector<std::string> names;
  for (int k = 0; k < num_trajectory_outcomes; ++k) names.emplace_back(trajectory_outcome_name(static_cast<TrajectoryOutcome>(k)));
  w.strings("/initial_states/outcome_names", names);
}

// /trajectories: the recorded runs, NaN / −1 padded to the longest.
void write_trajectories(Hdf5Writer& w, const PolicyTable& table, const VerifyResult& r) {
  const int n = table.state_dim();
  const auto T = static_cast<std::int64_t>(r.trajectories.size());
  w.scalar("/trajectories/count", T);
  if (T > 0) {
    std::int64_t H = 0;
    for (const auto& t : r.trajectories) H = std::max(H, t.length());
    const double nan = std::numeric_limits<double>::quiet_NaN();
    std::vector<double> x(static_cast<size_t>(T * H * n), nan), xh(x);
    std::vector<std::int32_t> lay(static_cast<size_t>(T * H), -1), dfa(lay), length, state, outcome;
    for (std::int64_t k = 0; k < T; ++k) {
      const TrajectoryRecord& t = r.trajectories[static_cast<size_t>(k)];
      std::copy(t.x.begin(), t.x.end(), x.begin() + k * H * n);
      std::copy(t.x_hat.begin(), t.x_hat.end(), xh.begin() + k * H * n);
      std::copy(t.layer.begin(), t.layer.end(), lay.begin() + k * H);
      std::copy(t.dfa_state.begin(), t.dfa_state.end(), dfa.begin() + k * H);
      length.push_back(static_cast<std::int32_t>(t.length()));
      state.push_back(static_cast<std::int32_t>(r.trajectory_state[static_cast<size_t>(k)]));
      outcome.push_back(static_cast<std::int32_t>(t.outcome));
    }
    w.array("/trajectories/x", x, {T, H, n});
    w.array("/trajectories/x_hat", xh, {T, H, n});
    w.array("/trajectories/layer", lay, {T, H});
    w.array("/trajectories/dfa_state", dfa, {T, H});
    w.array("/trajectories/length", length, {T});
    w.array("/trajectories/initial_state", state, {T});
    w.array("/trajectories/outcome", outcome, {T});
  }
}

}  // namespace

void write_verify_file(const std::string& path, const PolicyTable& table, const VerifyResult& r) {
  AtomicFile atomic(path);
  atomic.write([&](const std::string& temporary) {
    Hdf5Writer w(temporary);
    const auto L = static_cast<std::int64_t>(table.num_layers());
    w.attribute("mlsr_version", version_string);
    w.attribute("format", verify_file_format);
    w.attribute("problem_name", table.problem_name);

    w.scalar("/settings/samples", r.options.samples);
    w.scalar("/settings/seed", static_cast<std::int64_t>(r.options.seed));
    w.scalar("/settings/horizon", r.options.horizon);
    w.scalar("/settings/confidence", r.options.confidence);
    w.scalar("/settings/every", static_cast<std::int64_t>(r.options.every));
    w.scalar("/settings/threads", static_cast<std::int64_t>(r.threads));
    w.scalar("/settings/state_alpha", r.state_alpha);
    w.scalar("/settings/exit_alpha", r.exit_alpha);

    write_initial_states(w, table, r);

    w.vector("/layers/epsilon", table.epsilon);
    w.matrix("/exits/delta", r.delta);
    w.array("/exits/steps", as_doubles(r.exits.steps), {L, L});
    w.array("/exits/exits", as_doubles(r.exits.exits), {L, L});
    w.array("/exits/coupled_exits", as_doubles(r.exits.coupled_exits), {L, L});
    w.array("/exits/max_coupled_ratio", r.exits.max_coupled_ratio, {L, L});
    w.matrix("/exits/exit_rate", r.exit_rate);
    w.matrix("/exits/exit_ci_low", r.exit_ci_low);
    w.matrix("/exits/exit_ci_high", r.exit_ci_high);
    w.array("/exits/pass", r.exit_pass, {L, L});

    w.scalar("/result/pass", static_cast<std::int64_t>(r.pass));
    w.scalar("/result/states_pass", static_cast<std::int64_t>(r.states_pass));
    w.scalar("/result/exits_pass", static_cast<std::int64_t>(r.exits_pass));
    w.scalar("/result/coupling_sound", static_cast<std::int64_t>(r.coupling_sound));
    w.scalar("/result/checked_horizon", r.checked_horizon);
    w.scalar("/result/total_steps", r.exits.total_steps);
    w.scalar("/exits/input_violations", r.exits.input_violations);
    w.scalar("/exits/inputs_clamped", r.exits.inputs_clamped);

    write_trajectories(w, table, r);
    w.close();
  });
  atomic.commit();
}

}  // namespace mlsr
