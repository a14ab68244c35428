#include "plots/verification_data.hpp"

#include <cmath>
#include <limits>

#include "common/core/error.hpp"
#include "common/files/hdf5_input.hpp"
#include "verify/verify_file.hpp"

namespace mlsr::plots {

VerificationData verification_data(const PolicyTable& table, const VerifyResult& r) {
  VerificationData v;
  v.problem_name = table.problem_name;
  v.samples = r.options.samples;
  v.confidence = r.options.confidence;
  v.pass = r.pass;
  v.states_pass = r.states_pass;
  v.exits_pass = r.exits_pass;
  v.coupling_sound = r.coupling_sound;
  v.seconds = r.seconds;
  v.checked_horizon = r.checked_horizon;
  const auto m = static_cast<Eigen::Index>(r.states.size());
  v.x0.resize(m, table.state_dim());
  for (Eigen::Index s = 0; s < m; ++s) {
    const InitialStateResult& st = r.states[static_cast<size_t>(s)];
    v.x0.row(s) = st.x0.transpose();
    v.lower_bound.push_back(st.checked_bound);
    v.empirical.push_back(st.empirical);
    v.ci_low.push_back(st.interval.low);
    v.ci_high.push_back(st.interval.high);
    v.state_pass.push_back(st.pass ? 1 : 0);
    v.steps_mean.push_back(st.steps.mean);
    v.steps_quantiles.insert(v.steps_quantiles.end(), st.steps.quantiles.begin(), st.steps.quantiles.end());
  }
  v.delta = r.delta;
  v.exit_rate = r.exit_rate;
  v.exit_ci_low = r.exit_ci_low;
  v.exit_ci_high = r.exit_ci_high;
  const int L = table.num_layers();
  v.exit_steps = Eigen::MatrixXd::Zero(L, L);
  for (int a = 0; a < L; ++a)
    for (int b = 0; b < L; ++b)
      v.exit_steps(a, b) = static_cast<double>(r.exits.steps[static_cast<size_t>(a * L + b)]);
  v.outcome_names = {"accepted", "sink", "left_state_space", "no_layer", "horizon"};
  for (size_t k = 0; k < r.trajectories.size(); ++k) {
    const TrajectoryRecord& rec = r.trajectories[k];
    TrajectoryPath p;
    const auto len = static_cast<Eigen::Index>(rec.length());
    p.x.resize(len, rec.dim);
    p.x_hat.resize(len, rec.dim);
    for (Eigen::Index t = 0; t < len; ++t)
      for (int d = 0; d < rec.dim; ++d) {
        p.x(t, d) = rec.x[static_cast<size_t>(t * rec.dim + d)];
        p.x_hat(t, d) = rec.x_hat[static_cast<size_t>(t * rec.dim + d)];
      }
    p.layer.assign(rec.layer.begin(), rec.layer.end());
    p.initial_state = k < r.trajectory_state.size() ? static_cast<int>(r.trajectory_state[k]) : -1;
    p.outcome = static_cast<int>(rec.outcome);
    v.trajectories.push_back(std::move(p));
  }
  return v;
}

// The reader, one function per group, each checking presence, type, shape against
// the dimensions read before and value ranges (common/files/hdf5_input.hpp).
namespace {

struct VerifyDims {
  Extent m{"m", 0}, n{"n", 0}, L{"L", 0}, K{"outcomes", 0};
};

void read_settings_group(const Hdf5Input& in, VerificationData& v) {
  v.samples = in.integer("/settings/samples", 1, std::numeric_limits<std::int64_t>::max());
  v.confidence = in.real("/settings/confidence", ValueRange::between(0.0, 1.0));
}

void read_result_group(const Hdf5Input& in, VerificationData& v) {
  v.pass = in.integer("/result/pass", 0, 1) != 0;
  v.states_pass = in.integer("/result/states_pass", 0, 1) != 0;
  v.exits_pass = in.integer("/result/exits_pass", 0, 1) != 0;
  v.coupling_sound = in.integer("/result/coupling_sound", 0, 1) != 0;
  if (in.has("/result/checked_horizon"))
    v.checked_horizon = in.integer("/result/checked_horizon", 0, std::numeric_limits<std::int64_t>::max());
}

void read_initial_states_group(const Hdf5Input& in, VerificationData& v, VerifyDims& d) {
  v.x0 = in.matrix("/initial_states/x0", Extent::any("m"), Extent::any("n"));
  d.m.size = v.x0.rows();
  d.n.size = v.x0.cols();
  if (d.n.size < 1) in.fail("/initial_states/x0", "has no columns; expected m × n with n ≥ 1");
  const auto probability = ValueRange::probability();
  // The bound judged against (written since the bound within the horizon; before: the bound itself).
  v.lower_bound = in.reals("/initial_states/lower_bound", {d.m}, probability);
  if (in.has("/initial_states/checked_bound")) {
    in.reals("/initial_states/horizon_bound", {d.m}, probability);  // validated, not drawn
    v.lower_bound = in.reals("/initial_states/checked_bound", {d.m}, probability);
  }
  v.empirical = in.reals("/initial_states/empirical", {d.m}, probability);
  v.ci_low = in.reals("/initial_states/ci_low", {d.m}, probability);
  v.ci_high = in.reals("/initial_states/ci_high", {d.m}, probability);
  v.state_pass = in.flags("/initial_states/pass", {d.m});
  v.outcome_names = in.strings("/initial_states/outcome_names", Extent::any("outcomes"));
  d.K.size = static_cast<std::int64_t>(v.outcome_names.size());
  if (in.has("/initial_states/steps_quantiles")) {  // absent in files written before #28
    ValueRange steps = ValueRange::nonnegative();
    steps.allow_nan = true;  // no accepted run
    const std::vector<double> summary = in.reals("/initial_states/steps_to_accept", {d.m, Extent{"", 3}}, steps);
    v.steps_quantiles = in.integers("/initial_states/steps_quantiles", {d.m, Extent{"", steps_quantile_count}}, -1,
                                    std::numeric_limits<std::int32_t>::max());
    for (std::int64_t s = 0; s < d.m.size; ++s) {
      v.steps_mean.push_back(summary[static_cast<size_t>(3 * s)]);
      for (int k = 1; k < steps_quantile_count; ++k) {
        const auto at = static_cast<size_t>(s * steps_quantile_count + k);
        if (v.steps_quantiles[at] < v.steps_quantiles[at - 1])
          in.fail("/initial_states/steps_quantiles", "decreases in row " + std::to_string(s) + "; expected percentiles in ascending order");
      }
    }
  }
}

void read_exits_group(const Hdf5Input& in, VerificationData& v, VerifyDims& d) {
  const auto probability = ValueRange::probability();
  v.delta = in.matrix("/exits/delta", Extent::any("L"), Extent::any("L"), probability);
  d.L.size = v.delta.rows();
  v.delta = in.matrix("/exits/delta", d.L, d.L, probability);
  v.exit_rate = in.matrix("/exits/exit_rate", d.L, d.L, probability);
  v.exit_ci_low = in.matrix("/exits/exit_ci_low", d.L, d.L, probability);
  v.exit_ci_high = in.matrix("/exits/exit_ci_high", d.L, d.L, probability);
  v.exit_steps = in.matrix("/exits/steps", d.L, d.L, ValueRange::nonnegative());
}

void read_trajectories_group(const Hdf5Input& in, VerificationData& v, const VerifyDims& d) {
  const std::int64_t T = in.integer("/trajectories/count", 0, std::numeric_limits<std::int32_t>::max());
  if (T == 0) return;
  const Extent t{"T", T};
  std::vector<std::int64_t> shape;
  // NaN marks the entries after a trajectory's end.
  ValueRange padded = ValueRange::finite();
  padded.allow_nan = true;
  const std::vector<double> x = in.reals("/trajectories/x", {t, Extent::any("H"), d.n}, padded, &shape);
  const Extent h{"H", shape[1]};
  const std::vector<double> xh = in.reals("/trajectories/x_hat", {t, h, d.n}, padded);
  const std::vector<std::int32_t> layer = in.integers("/trajectories/layer", {t, h}, -1, d.L.size - 1);
  const std::vector<std::int32_t> length = in.integers("/trajectories/length", {t}, 0, h.size);
  const std::vector<std::int32_t> start = in.integers("/trajectories/initial_state", {t}, 0, d.m.size - 1);
  const std::vector<std::int32_t> outcome = in.integers("/trajectories/outcome", {t}, 0, d.K.size - 1);
  const std::int64_t H = h.size, n = d.n.size;
  for (std::int64_t k = 0; k < T; ++k) {
    TrajectoryPath p;
    const std::int64_t len = length[static_cast<size_t>(k)];
    p.x.resize(len, n);
    p.x_hat.resize(len, n);
    for (std::int64_t s = 0; s < len; ++s) {
      for (std::int64_t c = 0; c < n; ++c) {
        const auto idx = static_cast<size_t>((k * H + s) * n + c);
        if (!std::isfinite(x[idx]) || !std::isfinite(xh[idx]))
          in.fail(std::isfinite(x[idx]) ? "/trajectories/x_hat" : "/trajectories/x",
                  "holds " + std::to_string(x[idx]) + " / " + std::to_string(xh[idx]) + " at trajectory " +
                      std::to_string(k) + ", step " + std::to_string(s) + " (within its length " +
                      std::to_string(len) + "); expected finite numbers (NaN only after the end)");
        p.x(s, c) = x[idx];
        p.x_hat(s, c) = xh[idx];
      }
      p.layer.push_back(layer[static_cast<size_t>(k * H + s)]);
    }
    p.initial_state = start[static_cast<size_t>(k)];
    p.outcome = outcome[static_cast<size_t>(k)];
    v.trajectories.push_back(std::move(p));
  }
}

}  // namespace

VerificationData read_verification_file(const std::string& path) {
  const Hdf5Input in(path, verify_file_format, "an mlsr verify file", "write one with `mlsr verify POLICY.h5 -o VERIFY.h5`");
  VerificationData v;
  VerifyDims d;
  v.problem_name = in.attribute("problem_name");
  read_settings_group(in, v);
  read_result_group(in, v);
  read_initial_states_group(in, v, d);
  read_exits_group(in, v, d);
  read_trajectories_group(in, v, d);
  return v;
}

}  // namespace mlsr::plots
