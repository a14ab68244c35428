// One trajectory of the coupled system M̂‖M under the policy (SPEC §8).
//
// The real system x⁺ = A x + B u + a + Bw w with w ~ N(0, I) drawn from the trajectory's
// own engine, driven by the RefinedController (which draws the coupled ŵ). A run starts
// with reset(start) and ends when the DFA accepts (success), hits a sink, x̂ leaves X,
// no layer is available, or after `horizon` steps (undecided: a failure).
//
// Exit statistics, per pair (i, j) (row-major L×L): `steps` counts the steps that START
// inside R_i (‖x − x̂‖_D ≤ ε_i) with switch s_ij, `exits` those of them that END outside
// R_j (‖x⁺ − x̂⁺‖_D > ε_j), `coupled_exits` those that end outside R_j although the
// coupling held (ŵ_γ = w) — impossible when F_ij satisfies the LMI, so any count there
// is a soundness bug in the similarity quantification — and `max_coupled_ratio` the
// largest ‖x⁺ − x̂⁺‖_D / ε_j over coupled counted steps (≤ 1 when sound). Comparisons
// allow a relative 1e-12 on the squared distance for floating-point rounding.
// The hot loop (run) allocates nothing unless a TrajectoryRecord is given.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Dense>

#include "common/files/policy_table.hpp"
#include "verify/random_stream.hpp"
#include "verify/reduced_controller.hpp"
#include "verify/refined_controller.hpp"

namespace mlsr {

enum class TrajectoryOutcome : std::uint8_t { accepted, sink, left_state_space, no_layer, horizon };
inline constexpr int num_trajectory_outcomes = 5;
const char* trajectory_outcome_name(TrajectoryOutcome outcome);

struct ExitCounts {
  int num_layers = 0;
  std::vector<std::int64_t> steps, exits, coupled_exits;  // L×L, row = from-layer i
  std::vector<double> max_coupled_ratio;                  // L×L
  std::int64_t total_steps = 0;                           // every simulated step
  // The reduced-order relation R_r (policies with /reduction): steps that start with both
  // relations holding, those that end outside R_r, those of them whose truncated noise
  // lay in G (impossible when the reduction LMI is sound), the largest ‖e⁺‖_{D_r}/ε_r
  // over counted steps with the truncation holding, and steps whose input the actuator
  // clamp changed although both relations held (impossible when Û is shrunk soundly).
  std::int64_t reduction_steps = 0, reduction_exits = 0, reduction_truncated_exits = 0, reduction_clamped = 0;
  double reduction_max_ratio = 0.0;
  // The interface u = û + K (x − x̂) (SPEC §15): steps whose applied input left U although the
  // step started in its relation (must be 0: the quantification bounds the excursion by the
  // margin), and every step whose input was clamped to U (the actuator's saturation). With a
  // reduction: the clamps of u = u_r + Q x_r + K_r e while both relations held (= reduction_clamped).
  std::int64_t input_violations = 0, inputs_clamped = 0;

  explicit ExitCounts(int layers = 0);
  void add(const ExitCounts& other);  // order-independent (sums and maxima)
};

// The paths of one trajectory, state frame: entry t is the state before step t
// (entry 0 = the start); layer and DFA state are -1 after the run ended there.
struct TrajectoryRecord {
  int dim = 0;
  std::vector<double> x, x_hat;  // length × dim
  std::vector<std::int32_t> layer, dfa_state;
  TrajectoryOutcome outcome = TrajectoryOutcome::horizon;
  std::int64_t length() const { return static_cast<std::int64_t>(layer.size()); }
};

struct TrajectoryResult {
  TrajectoryOutcome outcome = TrajectoryOutcome::horizon;
  std::int64_t steps = 0;
  bool success() const { return outcome == TrajectoryOutcome::accepted; }
};

// With a /reduction group the simulated system is the FULL model (x⁺ = A x + B u + a + Bw w,
// w ~ N(0, I_p)) under the ReducedController; the exit counts per (i, j) are those of the
// grid relation between M̂ and M_r, the reduction_* counts those of R_r. A record then
// holds x_r and x̂ (the grid's space).
class CoupledSimulator {
 public:
  explicit CoupledSimulator(const PolicyTable& table);
  ~CoupledSimulator();
  TrajectoryResult run(const RunStart& start, std::int64_t horizon, RandomEngine& rng, ExitCounts& counts,
                       TrajectoryRecord* record = nullptr);
  RefinedController& controller() { return controller_; }

 private:
  TrajectoryResult run_reduced(const RunStart& start, std::int64_t horizon, RandomEngine& rng, ExitCounts& counts,
                               TrajectoryRecord* record);
  RefinedController controller_;
  std::unique_ptr<ReducedController> reduced_;
  Eigen::VectorXd full_w_, full_nu_, full_next_;
  std::vector<double> w_, z_next_, u_;
};

}  // namespace mlsr
