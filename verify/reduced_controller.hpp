// The controller of a reduced policy (SPEC §12): the full system M is controlled
// through the reduced model M_r, whose grid controller (RefinedController, SPEC §8)
// runs between M̂ and M_r.
//
// State: the full x, the reduced x_r (x_r frame) and the grid controller (x̂, q, i,
// which holds x_r in its grid frame). Each step:
//   u_r = the grid controller's applied input û + K_ij (x_r − x̂) (û without a grid interface,
//   RefinedController::applied_input), u = clamp_U(u_r + Q x_r + K_r (x − P x_r − c)) is applied;
//   with the realised state noise ν = x⁺ − A x − B u − a (= Bw w):
//   x_r⁺ = A_r x_r + B_r u_r + a_r + P⁺ν, the reduced model's normalised noise
//   v = S_r⁻¹ P⁺ ν drives the grid controller's coupling, and q⁺ = τ(q, L(C x⁺)) comes
//   from the FULL output.
// The clamp never acts while both relations hold (Û lies in U shrunk by the worst case of
// |Q x_r + K_r e| and the grid interface's margin, see synthesis.hpp interface_input_box and
// grid_input_box); `clamped` reports when it did
// (a soundness bug then) — outside the relations the guarantee has already counted the
// step as a failure, and the clamp keeps the actuator inside U regardless.
// Per step it reports whether (x_r, x) ∈ R_r held before and after, and whether the
// truncated Gaussian part (I − PP⁺)ν lay in G (then an exit is impossible when sound).
// The hot path (advance) allocates nothing.
#pragma once

#include <Eigen/Dense>

#include "common/files/policy_table.hpp"
#include "common/spec/relation.hpp"
#include "verify/random_stream.hpp"
#include "verify/refined_controller.hpp"

namespace mlsr {

struct ReducedStep {
  ControllerStep grid;            // the grid controller's step (between M̂ and M_r)
  bool grid_related = false;      // ‖x_r − x̂‖_D ≤ ε_i before the step
  bool start_related = false;     // (x_r, x) ∈ R_r before the step
  bool end_related = false;       // (x_r⁺, x⁺) ∈ R_r after it
  bool truncation_held = false;   // (I − PP⁺)ν ∈ G
  bool clamped = false;              // the input of this step was clamped into U
  bool clamped_in_relation = false;  // the input of this step was clamped although both relations held
  double end_distance2 = 0.0;     // e⁺ᵀ D_r e⁺
};

class ReducedController {
 public:
  explicit ReducedController(const PolicyTable& table);

  RunStatus reset(const RunStart& start);  // start.x0 is the full state
  RunStatus status() const { return grid_.status(); }
  const Eigen::VectorXd& applied_input() const { return u_; }  // u (valid while running)

  // Simulation: x⁺ and ν = x⁺ − A x − B u − a (full, user frame).
  ReducedStep advance(const Eigen::VectorXd& x_next, const Eigen::VectorXd& nu, RandomEngine& rng);
  // A real control loop: ν from the measured x⁺.
  ReducedStep update(const Eigen::VectorXd& x_measured, RandomEngine& rng);

  const RefinedController& grid_controller() const { return grid_; }
  const Eigen::VectorXd& state() const { return x_; }              // full x
  const Eigen::VectorXd& reduced_state() const { return x_r_; }    // x_r
  Eigen::VectorXd error() const { return x_ - m_.P * x_r_ - m_.c; }

 private:
  void decide_input();
  bool related(const Eigen::VectorXd& x, const Eigen::VectorXd& x_r, double* distance2);

  const PolicyTable& table_;
  const ReducedModel& m_;
  const ReducedRelation& rel_;
  RefinedController grid_;
  Eigen::MatrixXd truncation_coordinates_;  // H⁺(I − PP⁺): s = this · ν
  Eigen::MatrixXd reduced_noise_;           // S_r⁻¹ P⁺
  bool clamped_ = false, clamped_in_relation_ = false;
  // State and scratch.
  Eigen::VectorXd x_, x_r_, u_, u_r_, e_, x_r_next_, z_next_, v_, y_, s_;
};

}  // namespace mlsr
