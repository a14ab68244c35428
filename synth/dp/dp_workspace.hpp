// The DP's working state and the pieces of its Bellman operator (internal to synth/dp/; the
// public interface is robust_dp.hpp, the math SPEC §6 and docs/solver.md).
//
// Workspace: the values, choices and buffers of one run in the slot layout (slot_layout.hpp:
// per cell L × A values, contiguous), plus the mode flags that select which operator a sweep
// applies — T̃ (the DP), T̃^μ (`evaluate`, or a fixed policy), the upper operator T̂ (`upper`,
// the interval check), the linear part of a policy's evaluation (`linear`, policy steps) or
// the undecided probability (`undecided`).
//
// A sweep is two stages: W ← the successor aggregate of V (successor_values.cpp: the minimum
// over Q⁺_εj of v(x̂', q', ≤j)), then per cell and input the expectation of W under the
// abstraction folded into V_next and the choices (one kernel per abstraction:
// sweep_exact.cpp, sweep_contracted.cpp, sweep_snapped.cpp; the choice rule bellman_rule.hpp),
// then V ↔ V_next and the change it made (SweepChange). Every kernel visits inputs in
// ascending order and layers in ascending order, so all of them make the same choices and
// ties for the same kernel; no result depends on the thread count.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/dp/slot_layout.hpp"

namespace mlsr {
namespace dp {

// Dense working state in the layout the kernel wants (the SlotLayout it extends: the sizes,
// the active states and the present slots).
struct Workspace : SlotLayout {
  std::vector<double> V, V_next;   // N × L × A
  // Change of the last sweep and of the one before (per slot), for the extrapolation;
  // the last certified values and choices, restored when an extrapolation fails its check.
  std::vector<double> difference, previous_difference, saved_V;
  std::vector<std::int32_t> saved_input, saved_layer;
  std::vector<double> W;           // N × L × A: min over Q⁺ of v
  std::vector<double> W_read;      // distributed: W on the cells the kernel reads (DpCommunication)
  std::vector<std::int32_t> choice_input, choice_layer;  // N × L × A
  std::vector<std::int32_t> previous_input, previous_layer;  // the choices before this sweep (the incumbents)
  std::vector<std::uint8_t> cell_any;                    // N: some layer exists here
  std::vector<double> best;                              // N × L × A: exact and contracted modes' running maximum
  std::vector<std::uint8_t> input_used;                  // M: some slot's choice is this input
  const std::vector<std::uint8_t>* inside = nullptr;     // fast modes: W is 0 at cells not inside X
  std::int64_t min_parallel_cells = 0;
  int threads = 1;  // every parallel region's num_threads: the count the ThreadChooser chose for this sweep
  const DpCommunication* communication = nullptr;
  // The upper operator T̂ (docs/solver.md, interval check): expectations rounded up
  // (cost δ_ij − slack − cost_floor) instead of down.
  bool upper = false;
  // The linear evaluation of the current policy (policy steps, docs/solver.md): the
  // kernels in `evaluate` mode write Σ P·W (linear) or Σ P·W − cost − margin (affine)
  // without the clamp, and 0 at the frozen slots (clamped to 0 where linearised); W comes
  // from a vector by `selector` (per W slot: a V slot, or −1 for the constant 0, −2 for
  // the constant 1, which the linear part reads as 0).
  bool linear = false, affine = false;
  // A fixed policy (evaluate_robust_policy): every sweep evaluates the stored choices (T̃^μ).
  bool fixed = false;
  // The controller's layer after a step (evaluate_robust_policy with controller_values): per W
  // slot (x̂', j, b) the layer k ≤ j the controller takes there (BestLayer over the stored values),
  // −1 for none; empty: the best layer k ≤ j by the iterate itself (the DP's operator).
  std::vector<std::int8_t> controller_layer;
  // The worst-case probability of a run still undecided (RobustDpSettings::undecided): W is the
  // maximum over Q⁺ of the values at active successors (0 at accepting, sink, no layer).
  bool undecided = false;
  bool unit = false;  // linear part + 1 (the expected number of steps of the policy, for the interval check)
  double margin = 0.0;
  std::vector<std::int64_t> selector;
  std::vector<std::uint8_t> frozen;
  // The multiply-adds the exact, separable and snapped kernels have done in this run (each
  // sweep adds what its kernel does, counted from the structure it walks: the same for any
  // thread count). The block mode counts in its abstraction (multiply_adds_done).
  double multiply_adds = 0.0;

  const double* read() const { return W_read.empty() ? W.data() : W_read.data(); }
};

// The element-wise maximum over all ranks of a distributed run (nothing for one process).
// Every global decision of the solver (stopping, the monotone checks, the gap) is a max over
// slots — each thread and rank reduces its own slots, then this — so that it does not depend
// on the thread or rank count. (No decision is taken from a sum over slots; a sum would be
// formed per axis-0 row, rows in ascending order, through DpCommunication::sum_rows.)
inline void global_max(const Workspace& w, double* values, int count) {
  if (w.communication) w.communication->max(values, count);
}

// input_used, which decides the inputs a sweep visits, made the same on every rank (the
// "or" over the ranks; nothing for one process).
void share_used_inputs(Workspace& w);

// What one sweep did to the values: the sup-norm change and whether no slot
// decreased (monotone: V_before ≤ V_after everywhere — the certificate of the
// new values, docs/solver.md). w.difference holds V_after − V_before per slot
// afterwards; w.previous_difference the change of the sweep before.
struct SweepChange {
  double change = 0.0;
  bool monotone = true;   // no slot decreased
  bool antitone = true;   // no slot increased (the upper check: T̂(U) ≤ U)
};

// After a Jacobi sweep: the change V_next − V (per slot and its sup norm, reduced over the
// ranks), and V ← V_next.
SweepChange swap_values_and_measure_change(Workspace& w);

// The successor aggregate (successor_values.cpp). successor_minimum_at fills W at one cell:
// W(x̂', j, q) = min over q' ∈ Q⁺_εj(q, x̂') of v(x̂', q', j) (the maximum for the undecided
// probability); build_successor_minimum at every cell.
void successor_minimum_at(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors,
                          std::int64_t cell);
void build_successor_minimum(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors);
// Policy steps: the selectors and frozen slots of the linearisation at the current V, and W
// from a vector by those selectors.
void build_selectors(Workspace& w, const Dfa& dfa, const std::vector<EpsilonSuccessors>& successors);
void fill_selected(Workspace& w, const std::vector<double>& x);

// The kernels: one sweep of the operator Workspace's flags select (`evaluate`: the stored
// choices only), from V and W into V_next and the choices, then V ↔ V_next.
// Exact rows, Gauss–Seidel (serial, cell by cell; W updated as it goes) or Jacobi by input.
SweepChange sweep_exact_gauss_seidel(Workspace& w, const Abstraction& abs, const Dfa& dfa,
                                     const std::vector<EpsilonSuccessors>& successors, const Eigen::MatrixXd& delta,
                                     const LayerStructure& layers, bool evaluate);
SweepChange sweep_exact_by_input(Workspace& w, const Abstraction& abs, const Eigen::MatrixXd& delta,
                                 const LayerStructure& layers, bool evaluate);

// The fast modes' buffers: the expectations and the contraction's or convolution's scratch
// (separable and block: max(N, workspace_cells) × L·A; snapped: workspace_cells × L·A).
struct FastBuffers {
  std::vector<double> expectation, scratch;
};
// Separable and block: all cells' expectations for one input from the contractions.
SweepChange sweep_contracted(Workspace& w, const SeparableAbstraction& fast, FastBuffers& buffers,
                             const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate);
SweepChange sweep_contracted(Workspace& w, const BlockAbstraction& fast, FastBuffers& buffers,
                             const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate);
// Snapped: one convolution per sweep, then each input's expectation is a lookup.
SweepChange sweep_snapped(Workspace& w, const SnappedAbstraction& fast, FastBuffers& buffers,
                          const Eigen::MatrixXd& delta, const LayerStructure& layers, bool evaluate);

}  // namespace dp
}  // namespace mlsr
