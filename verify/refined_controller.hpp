// The refined controller for the real system M (SPEC §8, paper appendix): the policy
// of M̂ run on M through the interface u = û and the maximal coupling W_ij.
//
// State: the real state x, the abstract state x̂ (a cell centre), the DFA state q and
// the layer i, all in the grid frame internally (x = R z). Each step, in layer i at
// (x̂, q), the policy gives (û, j); apply u = û + K_ij (x − x̂) (input(), applied_input();
// K = 0 without an [interface]). When x⁺ is known:
//   x_Δ = x − x̂, γ = F_ij x_Δ, w the real noise, ŵ_γ from the maximal coupling of
//   N(0, I) and N(γ, I) given w (maximal_coupling.hpp), ŵ = ŵ_γ − γ,
//   x̂⁺ = Π(A x̂ + B û + a + Bw ŵ),  q⁺ = τ(q, L(C x⁺)) (the REAL output),
//   i⁺ = the best layer k ≤ j present at (x̂⁺, q⁺) (highest stored value, ties → the
//   lowest k; this is V(x̂⁺, q⁺, ≤j) of the DP).
// The run stops (status() ≠ running) when q⁺ is accepting, q⁺ is a sink, x̂⁺ leaves X
// (no cell), or no layer k ≤ j is present at (x̂⁺, q⁺). The error after the step is
// measured on the grid's unbounded lattice, so that exits from R_j are defined also
// when x̂⁺ has left X.
//
// Two ways to advance:
// - update(x_measured, rng): a real control loop. w is recovered as
//   Bw⁺(x⁺ − A x − B u − a) (least squares); throws Error when Bw lacks full column rank.
// - advance(z_next, w, rng): simulation, handed the sampled w and x⁺ (grid frame);
//   allocation-free.
// reset() starts a run from x0 with initial_decision (SPEC §6).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "common/files/policy_table.hpp"
#include "verify/grid_model.hpp"
#include "verify/random_stream.hpp"

namespace mlsr {

enum class RunStatus : std::uint8_t { running, accepted, sink, left_state_space, no_layer };
const char* run_status_name(RunStatus status);

// The start of a run from x0, computed once per initial state.
struct RunStart {
  InitialDecision decision;
  Eigen::VectorXd z0;  // x0 in the grid frame (with a reduction: of x_r0 = P⁺(x0 − c))
  Eigen::VectorXd x0;  // the given x0 (the full state with a reduction)
};
RunStart make_run_start(const PolicyTable& table, const Eigen::VectorXd& x0);  // x0: state frame (full when reduced)

// What one step did (for the exit statistics of the verifier).
struct ControllerStep {
  int from_layer = -1;           // i
  int switch_layer = -1;         // j of the switch s_ij chosen by the policy
  bool coupled = false;          // ŵ_γ = w
  double start_distance2 = 0.0;  // ‖x − x̂‖²_S (gauge of the relation's set) before the step
  double end_distance2 = 0.0;    // ‖x⁺ − x̂⁺‖²_S after it (x̂⁺ on the unbounded lattice)
  double state_scale = 0.0;      // max |z_k|, |ẑ_k| before and after: the rounding scale of the
                                 // errors (the membership rule of common/spec/relation.hpp)
  double gamma_norm = 0.0;       // ‖γ‖
};

class RefinedController {
 public:
  explicit RefinedController(const PolicyTable& table);

  RunStatus reset(const Eigen::VectorXd& x0);  // state frame
  RunStatus reset(const RunStart& start);

  RunStatus status() const { return status_; }
  int input_index() const { return input_; }  // index into Û (-1 when not running)
  Eigen::VectorXd input() const;              // the applied input (throws when not running)
  // THE applied input of the interface (SPEC §15): u = û + K_ij (x − x̂) in layer i switching
  // to j (u = û without an interface); u has m entries. Used by input(), update() and the verifier.
  void applied_input(double* u) const;
  bool has_interface() const { return !interface_.empty(); }
  int switch_layer() const { return switch_; }

  ControllerStep update(const Eigen::VectorXd& x_measured, RandomEngine& rng);  // state frame
  ControllerStep advance(const double* z_next, const double* w, RandomEngine& rng);
  // advance with the letter of q⁺ given (the reduced-order controller passes the FULL
  // system's output letter; z_next is then the reduced model's state).
  ControllerStep advance_with_letter(const double* z_next, const double* w, std::uint32_t letter, RandomEngine& rng);

  int layer() const { return layer_; }
  int dfa_state() const { return q_; }
  std::int64_t cell() const { return cell_; }
  Eigen::VectorXd state() const;           // x, state frame
  Eigen::VectorXd abstract_state() const;  // x̂, state frame
  const double* z() const { return z_.data(); }          // x, grid frame
  const double* z_hat() const { return z_hat_.data(); }  // x̂, grid frame
  const GridModel& model() const { return model_; }
  const PolicyTable& table() const { return table_; }

 private:
  void decide();  // input_ and switch_ from (layer_, q_, cell_)

  const PolicyTable& table_;
  GridModel model_;
  int L_ = 0;
  std::vector<double> gains_;  // [i·L + j] blocks of p×n, column-major
  std::vector<double> interface_;  // [i·L + j] blocks of m×n (K_ij), column-major; empty: u = û
  Eigen::MatrixXd noise_pinv_;  // Bw⁺ (p×n), empty when Bw lacks full column rank
  // State.
  RunStatus status_ = RunStatus::no_layer;
  int layer_ = -1, q_ = -1, input_ = -1, switch_ = -1;
  std::int64_t cell_ = -1;
  std::vector<double> z_, z_hat_;
  // Scratch.
  std::vector<double> error_, gamma_, w_gamma_, w_hat_, z_hat_next_, w_measured_, z_measured_;
};

}  // namespace mlsr
