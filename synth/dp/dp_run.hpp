// One run of the DP (internal to synth/dp/; the entry points are robust_dp.hpp's
// robust_dynamic_program and evaluate_robust_policy): the workspace (dp_workspace.hpp) and the
// solver's stages, each a member function with its contract, each defined in the file of its
// algorithm. The stages run in this order (run(), dp_run.cpp):
//   allocate          the workspace for L × active DFA states × cells, the kernel's buffers (dp_run.cpp)
//   certify_start     (a fixed policy with start values only) lowers the start until a sweep
//                     from it is monotone (policy_evaluation.cpp)
//   value_iteration   phase 1: sweeps from V ≡ 0, with extrapolation and policy steps, each
//                     kept only when the next sweep is monotone; returns `certified`
//                     (value_iteration.cpp; the policy steps policy_steps.cpp)
//   upper_check       (settings.upper_bound) the interval check: U′ ≥ the optimal value
//                     (interval_check.cpp)
//   policy_evaluation (not certified, or forced) phase 2: the stored policy from V ≡ 0
//                     (policy_evaluation.cpp)
//   write_result      the values, choices and U′ by (layer, DFA state, cell) (dp_run.cpp)
// Every sweep goes through sweep(): one kernel sweep (DpKernel: exact rows, separable, block or
// snapped) with the measured thread count, between interruption checks. The numbers and their
// order of operations are those of the single function this replaced (SPEC §6, docs/solver.md).
#pragma once


#include <chrono>
#include <cstdint>
#include <variant>
#include <vector>

#include <Eigen/Dense>

#include "synth/dp/dp_workspace.hpp"
#include "synth/dp/gmres.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/dp/thread_chooser.hpp"

namespace mlsr {
namespace dp {

using Clock = std::chrono::steady_clock;

// The abstraction a run sweeps: the exact sparse rows (Gauss–Seidel or Jacobi), or one of the
// three fast modes.
struct ExactKernel {
  const Abstraction* abstraction = nullptr;
  bool gauss_seidel = false;
};
using DpKernel = std::variant<ExactKernel, const SeparableAbstraction*, const BlockAbstraction*, const SnappedAbstraction*>;

// Below this tolerance the default margin κ = tolerance/1000 would be within the rounding of
// one sweep (~1e-13 on values near 1), so a check could not pass: no policy steps.
constexpr double min_policy_tolerance = 1e-9;

// The interval check's first start after a policy step adds this many times the error estimate
// q·Δ (docs/solver.md): 4, 16 and 64 measured on seven problems, 16 the fewest sweeps and
// smallest gaps together.
constexpr double upper_step_safety = 16.0;

// Loads a fixed policy and its start values into the workspace (evaluate_robust_policy;
// policy_evaluation.cpp).
void load_fixed_policy(Workspace& w, const FixedPolicy& policy);

class DpRun {
 public:
  // fixed: evaluate this policy (evaluate_robust_policy); nullptr: optimise (robust_dynamic_program).
  DpRun(const DpKernel& the_kernel, std::int64_t the_num_cells, int the_num_inputs, const Dfa& the_dfa,
        const std::vector<EpsilonSuccessors>& the_successors, const Eigen::MatrixXd& the_delta,
        const LayerStructure& the_layers, const RobustDpSettings& the_settings, const FixedPolicy* the_fixed);
  DpRun(const DpRun&) = delete;  // the GMRES operator's callbacks hold `this`
  DpRun& operator=(const DpRun&) = delete;

  RobustDpResult run();

 private:
  // Phase 1's pending check: the sweep after an extrapolation or a policy step decides it.
  enum class Pending { none, extrapolation, policy };

  // The state of phase 1 between its sweeps (value_iteration and its helpers).
  struct IterationState {
    bool certified = true;
    Pending checking = Pending::none;
    double theta = 0.0, previous_change = -1.0, previous_ratio = -1.0;
    int plain = 0;  // plain monotone sweeps since the last extrapolation check (or restore)
    std::int64_t policy_wait = 0, policy_backoff = 8;  // sweeps until a policy step may be taken again
    // The changes of the last consecutive plain monotone sweeps (reset by every check): the rate
    // of value iteration alone, (d_k / d_{k−4})^{1/4}, decides whether a policy step is worth it.
    static constexpr int run_window = 5;
    double run[run_window] = {};
    int run_count = 0;
  };

  // The cost of each phase (RobustDpResult::*_cost): seconds and the kernel's multiply-adds
  // since the previous phase ended.
  struct PhaseClock {
    explicit PhaseClock(const DpRun& the_run);
    void end(DpPhaseCost& cost, std::int64_t sweeps);
    const DpRun& run;
    Clock::time_point since;
    double work;
  };
  double kernel_multiply_adds() const;  // the kernel's count so far (Workspace::multiply_adds; block: its own)

  // dp_run.cpp: the set-up, the sweep, save/restore, progress reports and the result.
  // Sizes the workspace (every slot absent, V ≡ 0), the buffers of the kernel, of policy
  // steps and of save/restore; marks the present slots; loads a fixed policy; sets up the
  // thread choice and the GMRES operator of policy steps.
  void allocate();
  void allocate_kernel_buffers(std::size_t size);
  // One sweep of the kernel: T̃ (or T̃^μ when `evaluate` or the policy is fixed; the linear
  // part when w.linear) from V into V_next, then V ↔ V_next; the change it made.
  SweepChange kernel_sweep(bool evaluate);
  // kernel_sweep between interruption checks, with the measured thread count.
  SweepChange sweep(bool evaluate);
  // With settings.progress, a line on stderr at most once a second after a phase's first 2 s.
  void report(const char* what, std::int64_t sweeps, double residual, Clock::time_point phase_start,
              Clock::time_point& last_report) const;
  // The certified state (values and choices) kept while a candidate is checked.
  void save();
  void restore();
  // The convergence rate for the upper candidate: the largest of the last `recent` ratios of
  // two consecutive monotone sweeps' changes (an estimate of the slowest mode's rate).
  double rate_estimate() const;
  // The result by (layer, DFA state, cell): 1 at accepting states, the workspace's values and
  // choices at present slots, 0 and −1 elsewhere; U′ the same way when it was certified.
  void write_result();

  // dp_run_checkpoint.cpp: the state of a checkpoint (dp_checkpoint.hpp) taken, and resumed
  // from (sizes checked: an Error when it is not of this run's workspace).
  // The state's arrays are the workspace's own, lent (swapped in and back) for the write:
  // no copy, no memory beyond the file's buffers.
  void write_checkpoint(const IterationState& s, DpCheckpointPhase phase);
  void resume_from(DpCheckpointState& c, IterationState& s);
  // At a phase-1 sweep boundary with no candidate pending (or at its end, `phase`): a
  // checkpoint when due or when a stop was asked for, and then the stop (check_interruption throws).
  void checkpoint_boundary(const IterationState& s, DpCheckpointPhase phase = DpCheckpointPhase::value_iteration);
  // The test hook (DpCheckpoint::at_sweep) before a sweep.
  void announce_sweep();

  // value_iteration.cpp: phase 1 and its stopping rules.
  bool value_iteration();
  bool settle_pending_check(IterationState& s, const SweepChange& change);
  bool try_policy_step(IterationState& s, const SweepChange& change);
  bool reached_stop_values();
  double largest_value();

  // undecided_tail.cpp: the certified tail of the undecided probability and its stopping rule.
  bool reached_tail_margin();
  void tail_ratios(double out[3]);

  // policy_steps.cpp: the policy's linear evaluation solved by GMRES.
  void linear_sweep(const std::vector<double>& x, std::vector<double>& y, bool affine);
  void set_up_linear_operator();
  void row_ordered_dots(const std::vector<double>* const* vectors, int count, const std::vector<double>& v,
                        double* out);
  void linearise_at_V();
  bool policy_step(double last_change);

  // interval_check.cpp: the certified upper bound U′.
  void upper_sweeps_from(const std::vector<double>& margin, int rounds);
  void upper_check();
  void upper_sweeps_from_expected_steps(std::vector<double>& margin);

  // policy_evaluation.cpp: phase 2 and a fixed policy's start.
  void policy_evaluation();
  void certify_start();

  // The inputs of the run.
  DpKernel kernel;
  std::int64_t num_cells;
  int num_inputs;
  const Dfa& dfa;
  const std::vector<EpsilonSuccessors>& successors;
  const Eigen::MatrixXd& delta;
  const LayerStructure& layers;
  const RobustDpSettings& settings;
  const FixedPolicy* fixed;
  Clock::time_point start;

  Workspace w;
  std::vector<double> stop_target;  // settings.stop_values by workspace slot
  // settings.undecided: the values at the last power-of-two sweep tail_copy_at, and the recent
  // bounds f · max ũ (undecided_tail.cpp).
  std::vector<double> tail_copy;
  std::int64_t tail_copy_at = 0;
  static constexpr int tail_stall_window = 32;  // the stalled rule's look-back in sweeps
  double tail_bounds[tail_stall_window + 1] = {};
  FastBuffers buffers;
  RobustDpResult result;
  const DpCommunication* comm = nullptr;
  const DpCheckpoint* checkpoint = nullptr;  // settings.checkpoint
  // While phase 1 writes checkpoints a stop waits for its next boundary (checkpoint_boundary).
  bool defer_stop = false;
  DpSweepPhase stage = DpSweepPhase::value_iteration;  // the phase of the sweeps now (announce_sweep)
  std::int64_t stage_sweeps[4] = {};
  std::int64_t row_cells = 1;
  bool policy_steps = false;  // policy steps can run on this problem (policy_steps_can_run and the rows)

  // The chosen count (w.threads) stays in force between sweeps too (extrapolation, checks,
  // policy steps, the interval check): on a busy machine each region run with the full team
  // can wait a scheduler time slice for its descheduled thread.
  int most_threads = 1;  // thread_count(settings.threads), set by allocate()
  ThreadChooser chooser{1};

  static constexpr int recent = 8;  // rate_estimate's window
  double ratios[recent] = {};
  int ratio_count = 0;

  // Policy steps and the second start of the interval check.
  Gmres gmres;
  GmresOperator op;
  std::vector<double> row_partials;
  std::int64_t rows = 0;    // axis-0 rows of row_cells cells (policy steps only)
  double kappa = 0.0;       // the policy-evaluation margin κ
  double step_margin = 0.0;  // κ of the current step
  bool unit_rhs = false;    // the residual of φ = Aφ + 1 instead of x = A x + b
  std::vector<double> candidate;
  double step_taken_at = 0.0;  // the last sweep's change when the latest policy step was taken
  bool ended_by_policy_step = false;  // the last phase-1 sweep was the check of a policy step
};

}  // namespace dp
}  // namespace mlsr
