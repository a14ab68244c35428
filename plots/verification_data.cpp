#include "plots/verification_data.hpp"

#include <cmath>

#include "common/error.hpp"
#include "common/hdf5_io.hpp"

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
  const auto m = static_cast<Eigen::Index>(r.states.size());
  v.x0.resize(m, table.state_dim());
  for (Eigen::Index s = 0; s < m; ++s) {
    const InitialStateResult& st = r.states[static_cast<size_t>(s)];
    v.x0.row(s) = st.x0.transpose();
    v.lower_bound.push_back(st.lower_bound);
    v.empirical.push_back(st.empirical);
    v.ci_low.push_back(st.interval.low);
    v.ci_high.push_back(st.interval.high);
    v.state_pass.push_back(st.pass ? 1 : 0);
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

VerificationData read_verification_file(const std::string& path) {
  Hdf5Reader f(path);
  if (!f.has("/initial_states/lower_bound") || !f.has("/result/pass"))
    throw Error(path + " is not an mlsr verify file (no /initial_states/lower_bound or /result/pass); write one "
                       "with `mlsr verify POLICY.h5 -o VERIFY.h5`");
  VerificationData v;
  v.problem_name = f.attribute("problem_name");
  v.samples = f.integer("/settings/samples");
  v.confidence = f.scalar("/settings/confidence");
  v.pass = f.integer("/result/pass") != 0;
  v.states_pass = f.integer("/result/states_pass") != 0;
  v.exits_pass = f.integer("/result/exits_pass") != 0;
  v.coupling_sound = f.integer("/result/coupling_sound") != 0;
  v.x0 = f.matrix("/initial_states/x0");
  v.lower_bound = f.doubles("/initial_states/lower_bound");
  v.empirical = f.doubles("/initial_states/empirical");
  v.ci_low = f.doubles("/initial_states/ci_low");
  v.ci_high = f.doubles("/initial_states/ci_high");
  v.state_pass = f.bytes("/initial_states/pass");
  v.delta = f.matrix("/exits/delta");
  v.exit_rate = f.matrix("/exits/exit_rate");
  v.exit_ci_low = f.matrix("/exits/exit_ci_low");
  v.exit_ci_high = f.matrix("/exits/exit_ci_high");
  v.exit_steps = f.matrix("/exits/steps");
  if (f.has("/initial_states/outcome_names")) v.outcome_names = f.strings("/initial_states/outcome_names");
  const std::int64_t T = f.has("/trajectories/count") ? f.integer("/trajectories/count") : 0;
  if (T > 0) {
    std::vector<std::int64_t> shape;
    const std::vector<double> x = f.doubles("/trajectories/x", &shape);
    const std::vector<double> xh = f.doubles("/trajectories/x_hat");
    const std::vector<std::int32_t> layer = f.ints("/trajectories/layer");
    const std::vector<std::int32_t> length = f.ints("/trajectories/length");
    const std::vector<std::int32_t> start = f.ints("/trajectories/initial_state");
    const std::vector<std::int32_t> outcome = f.ints("/trajectories/outcome");
    if (shape.size() != 3) throw Error(path + ": /trajectories/x is not T × H × n");
    const std::int64_t H = shape[1], n = shape[2];
    for (std::int64_t k = 0; k < T; ++k) {
      TrajectoryPath p;
      const std::int64_t len = length[static_cast<size_t>(k)];
      p.x.resize(len, n);
      p.x_hat.resize(len, n);
      for (std::int64_t t = 0; t < len; ++t) {
        for (std::int64_t d = 0; d < n; ++d) {
          const auto idx = static_cast<size_t>((k * H + t) * n + d);
          p.x(t, d) = x[idx];
          p.x_hat(t, d) = xh[idx];
        }
        p.layer.push_back(layer[static_cast<size_t>(k * H + t)]);
      }
      p.initial_state = start[static_cast<size_t>(k)];
      p.outcome = outcome[static_cast<size_t>(k)];
      v.trajectories.push_back(std::move(p));
    }
  }
  return v;
}

}  // namespace mlsr::plots
