#include "verify/reduced_controller.hpp"

#include <algorithm>
#include <cmath>

#include "common/logic/epsilon_labels.hpp"
#include "common/core/error.hpp"

namespace mlsr {

ReducedController::ReducedController(const PolicyTable& table)
    : table_(table),
      m_((ensure(table.reduction.has_value(), "ReducedController needs a policy with /reduction"), table.reduction->model)),
      rel_(table.reduction->relation),
      grid_(table) {
  const Eigen::Index n = m_.full_dim(), r = m_.reduced_dim();
  const Eigen::MatrixXd complement = Eigen::MatrixXd::Identity(n, n) - m_.P * m_.P_pinv;
  truncation_coordinates_ = rel_.truncation_basis.cols() > 0
                                ? Eigen::MatrixXd(rel_.truncation_basis.completeOrthogonalDecomposition().pseudoInverse() * complement)
                                : Eigen::MatrixXd(0, n);
  reduced_noise_ = m_.noise_factor.triangularView<Eigen::Lower>().solve(m_.P_pinv);
  x_ = Eigen::VectorXd::Zero(n);
  e_ = x_;
  x_r_ = Eigen::VectorXd::Zero(r);
  x_r_next_ = z_next_ = v_ = x_r_;
  u_ = Eigen::VectorXd::Zero(m_.B.cols());
  u_r_ = u_;
  y_ = Eigen::VectorXd::Zero(m_.C.rows());
  s_ = Eigen::VectorXd::Zero(truncation_coordinates_.rows());
}

namespace {

// (x̂, x_r) ∈ R_i of the grid controller's current layer, by the relation's one rule.
bool in_grid_relation(const RefinedController& grid) {
  const GridModel& gm = grid.model();
  double err[64];
  std::vector<double> large;
  double* e = err;
  if (gm.n > 64) {
    large.resize(static_cast<size_t>(gm.n));
    e = large.data();
  }
  double scale = 0.0;
  for (int k = 0; k < gm.n; ++k) {
    e[k] = grid.z()[k] - grid.z_hat()[k];
    scale = std::max({scale, std::abs(grid.z()[k]), std::abs(grid.z_hat()[k])});
  }
  return within(gm.relation, gm.distance_squared(e), grid.table().epsilon(grid.layer()), scale);
}

}  // namespace

bool ReducedController::related(const Eigen::VectorXd& x, const Eigen::VectorXd& x_r, double* distance2) {
  e_.noalias() = x - m_.c;
  e_.noalias() -= m_.P * x_r;
  const double d2 = gauge_squared(rel_.set, e_);
  if (distance2) *distance2 = d2;
  return within(rel_.set, d2, rel_.epsilon, x.cwiseAbs().maxCoeff());
}

void ReducedController::decide_input() {
  grid_.applied_input(u_r_.data());  // u_r = û + K_ij (x_r − x̂) (u_r = û without a grid interface)
  e_.noalias() = x_ - m_.c;
  e_.noalias() -= m_.P * x_r_;
  u_ = u_r_;
  u_.noalias() += m_.Q * x_r_;
  u_.noalias() += rel_.K * e_;
  const auto& U = *table_.reduction;
  bool clamped = false;
  for (Eigen::Index k = 0; k < u_.size(); ++k) {
    const double c = std::clamp(u_(k), U.input_lower(k), U.input_upper(k));
    if (c != u_(k)) clamped = true;
    u_(k) = c;
  }
  // Both relations at this state: the grid one in the current layer, and R_r.
  clamped_ = clamped;
  clamped_in_relation_ = false;
  if (clamped) {
    const bool grid_related = in_grid_relation(grid_);
    clamped_in_relation_ = grid_related && related(x_, x_r_, nullptr);
  }
}

RunStatus ReducedController::reset(const RunStart& start) {
  ensure(start.x0.size() == m_.full_dim(), "ReducedController::reset: the start has no full state");
  x_ = start.x0;
  x_r_ = m_.reduce(x_);
  const RunStatus status = grid_.reset(start);
  if (status == RunStatus::running) decide_input();
  return status;
}

ReducedStep ReducedController::advance(const Eigen::VectorXd& x_next, const Eigen::VectorXd& nu, RandomEngine& rng) {
  ensure(grid_.status() == RunStatus::running, "ReducedController::advance: the run has ended");
  ReducedStep step;
  step.clamped = clamped_;
  step.clamped_in_relation = clamped_in_relation_;
  step.start_related = related(x_, x_r_, nullptr);
  step.grid_related = in_grid_relation(grid_);
  // Truncation: s = H⁺(I − PP⁺)ν, inside G iff every |s_l| ≤ z.
  step.truncation_held = true;
  if (s_.size() > 0) {
    s_.noalias() = truncation_coordinates_ * nu;
    step.truncation_held = s_.cwiseAbs().maxCoeff() <= rel_.truncation_radius;
  }
  // x_r⁺ = A_r x_r + B_r u_r + a_r + P⁺ν; v = S_r⁻¹ P⁺ ν.
  x_r_next_ = m_.a_r;
  x_r_next_.noalias() += m_.A_r * x_r_;
  x_r_next_.noalias() += m_.B_r * u_r_;
  x_r_next_.noalias() += m_.P_pinv * nu;
  v_.noalias() = reduced_noise_ * nu;
  z_next_.noalias() = table_.frame.transpose() * x_r_next_;
  // The grid frame's noise: the policy's model noise is Rᵀ S_r v (frame R).
  y_.noalias() = m_.C * x_next;
  const std::uint32_t letter = letter_at(y_, table_.regions);
  step.grid = grid_.advance_with_letter(z_next_.data(), v_.data(), letter, rng);
  x_ = x_next;
  x_r_ = x_r_next_;
  step.end_related = related(x_, x_r_, &step.end_distance2);
  if (grid_.status() == RunStatus::running) decide_input();
  return step;
}

ReducedStep ReducedController::update(const Eigen::VectorXd& x_measured, RandomEngine& rng) {
  if (x_measured.size() != m_.full_dim())
    throw Error("ReducedController::update: measured state has dimension " + std::to_string(x_measured.size()) +
                ", the full model has " + std::to_string(m_.full_dim()));
  const Eigen::VectorXd nu = x_measured - m_.A * x_ - m_.B * u_ - m_.a;
  return advance(x_measured, nu, rng);
}

}  // namespace mlsr
