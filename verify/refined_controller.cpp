#include "verify/refined_controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/files/best_layer.hpp"
#include "common/core/error.hpp"
#include "verify/maximal_coupling.hpp"

namespace mlsr {

const char* run_status_name(RunStatus status) {
  switch (status) {
    case RunStatus::running: return "running";
    case RunStatus::accepted: return "accepted";
    case RunStatus::sink: return "sink";
    case RunStatus::left_state_space: return "left_state_space";
    case RunStatus::no_layer: return "no_layer";
  }
  return "?";
}

RunStart make_run_start(const PolicyTable& table, const Eigen::VectorXd& x0) {
  if (x0.size() != table.user_state_dim())
    throw Error("initial state has dimension " + std::to_string(x0.size()) + ", the model has " +
                std::to_string(table.user_state_dim()));
  const Eigen::VectorXd grid_point = table.reduction ? table.reduction->model.reduce(x0) : x0;
  return {initial_decision(table, x0), table.frame.transpose() * grid_point, x0};
}

RefinedController::RefinedController(const PolicyTable& table) : table_(table), model_(table), L_(table.num_layers()) {
  const int n = model_.n, p = model_.p;
  ensure(static_cast<int>(table.F.size()) == L_ * L_, "RefinedController: F has the wrong number of blocks");
  for (int i = 0; i < L_; ++i)
    for (int j = 0; j < L_; ++j) {
      const Eigen::MatrixXd& f = table.gain(i, j);
      ensure(f.rows() == p && f.cols() == n, "RefinedController: F_ij has the wrong shape");
      gains_.insert(gains_.end(), f.data(), f.data() + f.size());
    }
  if (!table.K.empty()) {
    const int m = model_.m;
    ensure(static_cast<int>(table.K.size()) == L_ * L_, "RefinedController: K has the wrong number of blocks");
    for (const Eigen::MatrixXd& k : table.K) {
      ensure(k.rows() == m && k.cols() == n, "RefinedController: K_ij has the wrong shape");
      interface_.insert(interface_.end(), k.data(), k.data() + k.size());
    }
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(table.Bw);
  if (qr.rank() == p) noise_pinv_ = table.Bw.completeOrthogonalDecomposition().pseudoInverse();
  z_.assign(static_cast<size_t>(n), 0.0);
  z_hat_ = error_ = z_hat_next_ = z_measured_ = z_;
  gamma_.assign(static_cast<size_t>(p), 0.0);
  w_gamma_ = w_hat_ = w_measured_ = gamma_;
}

void RefinedController::decide() {
  const auto k = static_cast<size_t>(table_.index(layer_, q_, cell_));
  input_ = table_.input[k];
  switch_ = table_.next_layer[k];
  ensure(input_ >= 0 && input_ < table_.inputs.rows() && switch_ >= 0 && switch_ < L_,
         "RefinedController: the policy has no action at (layer " + std::to_string(layer_) + ", DFA state " +
             std::to_string(q_) + ", cell " + std::to_string(cell_) + ") where the layer is present");
}

RunStatus RefinedController::reset(const Eigen::VectorXd& x0) { return reset(make_run_start(table_, x0)); }

RunStatus RefinedController::reset(const RunStart& start) {
  const InitialDecision& d = start.decision;
  for (int k = 0; k < model_.n; ++k) z_[static_cast<size_t>(k)] = start.z0(k);
  cell_ = d.cell;
  q_ = d.dfa_state;
  layer_ = d.layer;
  input_ = switch_ = -1;
  if (d.cell < 0) return status_ = RunStatus::left_state_space;
  for (int k = 0; k < model_.n; ++k) z_hat_[static_cast<size_t>(k)] = table_.centers(d.cell, k);
  if (table_.dfa.accepting[static_cast<size_t>(q_)]) return status_ = RunStatus::accepted;
  if (table_.dfa.sink[static_cast<size_t>(q_)]) return status_ = RunStatus::sink;
  if (d.layer < 0) return status_ = RunStatus::no_layer;
  status_ = RunStatus::running;
  decide();
  return status_;
}

Eigen::VectorXd RefinedController::input() const {
  if (status_ != RunStatus::running)
    throw Error(std::string("RefinedController::input: the run has ended (") + run_status_name(status_) + ")");
  Eigen::VectorXd u(model_.m);
  applied_input(u.data());
  return u;
}

void RefinedController::applied_input(double* u) const {
  ensure(status_ == RunStatus::running && input_ >= 0, "RefinedController::applied_input: the run has ended");
  const int n = model_.n, m = model_.m;
  for (int r = 0; r < m; ++r) u[r] = table_.inputs(input_, r);
  if (interface_.empty()) return;
  const double* k = interface_.data() + static_cast<std::ptrdiff_t>(layer_ * L_ + switch_) * m * n;
  for (int c = 0; c < n; ++c) {
    const double e = z_[static_cast<size_t>(c)] - z_hat_[static_cast<size_t>(c)];
    for (int r = 0; r < m; ++r) u[r] += k[c * m + r] * e;
  }
}

Eigen::VectorXd RefinedController::state() const {
  return table_.frame * Eigen::Map<const Eigen::VectorXd>(z_.data(), model_.n);
}

Eigen::VectorXd RefinedController::abstract_state() const {
  return table_.frame * Eigen::Map<const Eigen::VectorXd>(z_hat_.data(), model_.n);
}

ControllerStep RefinedController::update(const Eigen::VectorXd& x_measured, RandomEngine& rng) {
  if (status_ != RunStatus::running)
    throw Error(std::string("RefinedController::update: the run has ended (") + run_status_name(status_) + ")");
  if (table_.reduction)
    throw Error("RefinedController::update: the policy has a /reduction group; its controller is ReducedController "
                "(reduced_controller.hpp), which measures the full state");
  if (noise_pinv_.size() == 0)
    throw Error("RefinedController::update: Bw (" + std::to_string(table_.Bw.rows()) + "×" +
                std::to_string(table_.Bw.cols()) +
                ") does not have full column rank, so the noise cannot be recovered from a measured state");
  if (x_measured.size() != model_.n)
    throw Error("RefinedController::update: measured state has dimension " + std::to_string(x_measured.size()) +
                ", the model has " + std::to_string(model_.n));
  const Eigen::VectorXd z_next = table_.frame.transpose() * x_measured;
  std::fill(w_measured_.begin(), w_measured_.end(), 0.0);
  if (interface_.empty()) {
    model_.successor(z_.data(), input_, w_measured_.data(), z_measured_.data());  // A z + B û + a
  } else {
    const Eigen::VectorXd u = input();
    model_.successor_at(z_.data(), u.data(), w_measured_.data(), z_measured_.data());  // A z + B u + a
  }
  const Eigen::VectorXd residual = z_next - Eigen::Map<const Eigen::VectorXd>(z_measured_.data(), model_.n);
  const Eigen::VectorXd w = noise_pinv_ * residual;
  return advance(z_next.data(), w.data(), rng);
}

ControllerStep RefinedController::advance(const double* z_next, const double* w, RandomEngine& rng) {
  return advance_with_letter(z_next, w, model_.letter(z_next), rng);
}

ControllerStep RefinedController::advance_with_letter(const double* z_next, const double* w, std::uint32_t letter,
                                                      RandomEngine& rng) {
  ensure(status_ == RunStatus::running, "RefinedController::advance: the run has ended");
  const int n = model_.n, p = model_.p;
  ControllerStep step;
  step.from_layer = layer_;
  step.switch_layer = switch_;
  double scale = 0.0;
  for (int k = 0; k < n; ++k) {
    error_[static_cast<size_t>(k)] = z_[static_cast<size_t>(k)] - z_hat_[static_cast<size_t>(k)];
    scale = std::max({scale, std::abs(z_[static_cast<size_t>(k)]), std::abs(z_hat_[static_cast<size_t>(k)])});
  }
  step.start_distance2 = model_.distance_squared(error_.data());
  // γ = F_ij x_Δ.
  const double* f = gains_.data() + static_cast<std::ptrdiff_t>(layer_ * L_ + switch_) * p * n;
  double g2 = 0.0;
  for (int r = 0; r < p; ++r) {
    double g = 0.0;
    for (int c = 0; c < n; ++c) g += f[c * p + r] * error_[static_cast<size_t>(c)];
    gamma_[static_cast<size_t>(r)] = g;
    g2 += g * g;
  }
  step.gamma_norm = std::sqrt(g2);
  step.coupled = draw_maximal_coupling({w, static_cast<size_t>(p)}, gamma_, w_gamma_, rng);
  for (int r = 0; r < p; ++r) w_hat_[static_cast<size_t>(r)] = w_gamma_[static_cast<size_t>(r)] - gamma_[static_cast<size_t>(r)];
  // x̂⁺ = Π(A x̂ + B û + a + Bw ŵ), or Π(Π(A x̂ + B û + a) + Bw ŵ) for a snapped abstraction.
  model_.abstract_successor(z_hat_.data(), input_, w_hat_.data(), z_hat_next_.data());
  const std::int64_t next_cell = model_.project(z_hat_next_.data(), z_hat_.data());
  for (int k = 0; k < n; ++k) {
    z_[static_cast<size_t>(k)] = z_next[k];
    error_[static_cast<size_t>(k)] = z_next[k] - z_hat_[static_cast<size_t>(k)];
    scale = std::max({scale, std::abs(z_next[k]), std::abs(z_hat_[static_cast<size_t>(k)])});
  }
  step.end_distance2 = model_.distance_squared(error_.data());
  step.state_scale = scale;
  // q⁺ from the real output.
  q_ = table_.dfa.next(q_, letter);
  cell_ = next_cell;
  input_ = -1;
  const int target = switch_;
  switch_ = -1;
  if (table_.dfa.accepting[static_cast<size_t>(q_)]) {
    status_ = RunStatus::accepted;
    return step;
  }
  if (table_.dfa.sink[static_cast<size_t>(q_)]) {
    status_ = RunStatus::sink;
    return step;
  }
  if (cell_ < 0) {
    status_ = RunStatus::left_state_space;
    return step;
  }
  // V(x̂⁺, q⁺, ≤j): the best layer k ≤ j present there (common/files/best_layer.hpp: ties → lowest k).
  BestLayer best;
  for (int k = 0; k <= target; ++k)
    if (table_.present(k, cell_, q_)) best.offer(k, table_.value[static_cast<size_t>(table_.index(k, q_, cell_))]);
  layer_ = best.layer;
  if (best.layer < 0) {
    status_ = RunStatus::no_layer;
    return step;
  }
  decide();
  return step;
}

}  // namespace mlsr
