// The synthesised controller and its guarantee, as stored in POLICY.h5
// (SPEC §7, §11; layout in docs/policy-format.md). Everything the verifier,
// the query command and the plots need, with no reference to the problem
// file's parser: a plain struct of arrays.
//
// Indices are 0-based. Model matrices are in the grid frame z = Rᵀ x
// (R = frame); points given by users are in the state frame x.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/model/cell_rule.hpp"
#include "common/logic/dfa.hpp"
#include "common/spec/problem.hpp"
#include "common/spec/relation.hpp"
#include "common/reduction/reduction.hpp"

namespace mlsr {

struct PolicyTable {
  std::string mlsr_version;
  std::string problem_text;  // the TOML as given
  std::string problem_name;

  // Normalised model, grid frame: z⁺ = A z + B u + offset + Bw w, y = C z, w ~ N(0, I).
  Eigen::MatrixXd A, B, C, Bw;
  Eigen::VectorXd offset, noise_std;
  Eigen::MatrixXd frame;  // R: x = R z
  Eigen::VectorXd state_lower, state_upper;  // X in the state frame

  // Grid (grid frame).
  Eigen::VectorXd grid_lower, grid_upper, widths;
  std::vector<std::int32_t> cells;
  std::vector<std::uint8_t> inside;
  Eigen::MatrixXd centers;  // cells × n
  Eigen::MatrixXd inputs;   // Û: inputs × m

  Dfa dfa;
  std::vector<Region> regions;  // region k ↔ letter bit k

  // Layers.
  Eigen::VectorXd epsilon;
  // The grid layers' unit error set S (SPEC §15), the relation value with the gains K below:
  // its shape and the ellipsoid's D or the box's half-widths w (grid frame).
  ErrorSet set;
  Eigen::MatrixXd delta, r, lambda;
  std::vector<Eigen::MatrixXd> F;  // [i·L + j]: p × n
  // The interface u = û + K_ij (x − x̂) (SPEC §15), [i·L + j]: m × n (grid frame); empty when
  // u = û. input_margin: the reserve per input axis (Û lies in U shrunk by it), empty when none.
  std::vector<Eigen::MatrixXd> K;
  Eigen::VectorXd input_margin;
  Eigen::VectorXd input_lower, input_upper;  // U (with feedback; the verifier counts u ∉ U)
  std::vector<std::uint8_t> cover;          // L × cells
  std::vector<std::uint8_t> state_present;  // L × Q
  bool optimised_switching = true;

  // Policy, each L × Q × cells (C order), see RobustDpResult.
  std::vector<double> value;
  std::vector<std::int32_t> input, next_layer;
  // The expected number of steps until the run is decided (accepted, or failed) under the stored
  // policy on the abstraction, worst case over the ε-successors (docs/solver.md, "Steps to
  // acceptance"), L × Q × cells like value: 0 at accepting q and where the layer does not exist,
  // +inf where the policy may never decide. Empty when not computed (progress_slack = 0, older
  // files, distributed runs).
  std::vector<double> expected_steps;

  // The stored policy's bound within `horizon` steps (synth/dp/horizon_bound.hpp, SPEC §8: what the
  // verifier's runs of that many steps can check), L × Q × cells like value and never above it,
  // after `horizon_sweeps` sweeps from 0; per cell centre the initial decision's
  // (initial_horizon_bound). horizon 0 and empty arrays where it was not computed (older files).
  std::int64_t horizon = 0, horizon_sweeps = 0;
  std::vector<double> horizon_value, initial_horizon_bound;

  // Per cell centre x0 = x̂: the guaranteed lower bound, the layer it is
  // attained in and q̄0 = τ(q0, L(C x0)). Layer -1 where the bound is 0 or q̄0 is accepting.
  std::vector<double> initial_lower_bound;
  std::vector<std::int32_t> initial_layer, initial_dfa_state;

  // Convergence and accounting.
  std::int64_t iterations = 0, evaluation_iterations = 0;
  bool converged = false, evaluation_converged = false;
  double residual = 0.0, evaluation_residual = 0.0;
  // The values are certified by a monotone last sweep (docs/solver.md); extrapolation steps kept / rejected.
  bool certified = false;
  std::int64_t extrapolations_accepted = 0, extrapolations_rejected = 0;
  // Policy steps (docs/solver.md) kept / refused by their check sweep, and their GMRES
  // products, a part of `iterations`.
  std::int64_t policy_steps_accepted = 0, policy_steps_rejected = 0, policy_sweeps = 0;
  // The certified gap: max over active slots of (upper − lower value), the upper values a
  // checked upper bound of the optimal robust value on the abstraction (docs/solver.md,
  // interval check); −1 when no upper bound was certified; upper_iterations its sweeps.
  double gap = -1.0;
  std::int64_t upper_iterations = 0;
  // The progress optimisation (docs/solver.md, "Steps to acceptance"): the slack η used (0: off),
  // the unrestricted optimum's bound the re-evaluated one is compared with (largest drop over
  // the active slots and at the cell centres' initial bounds), and the sweeps of the steps'
  // iteration and of the re-evaluation (not in `iterations`). Absent in older files (0).
  double progress_slack = 0.0, progress_drop = 0.0, progress_initial_drop = 0.0;
  std::int64_t progress_sweeps = 0, progress_evaluation_sweeps = 0;
  std::string abstraction_method = "exact";  // "exact" | "separable" | "snapped" | "block" (the verifier's x̂⁺)
  std::string abstraction_blocks;            // block mode: its blocks, e.g. "{x1, x3} {x2, x4}" (blocks_text)
  // The separable mode's factor threshold, "scaled" | "tolerance" (abstraction.separable_threshold);
  // stored with the separable method only (older files: "scaled", the only one then).
  std::string separable_threshold = "scaled";
  double truncation_tolerance = 0.0, max_truncated_mass = 0.0, max_truncation_bound = 0.0;
  double synthesis_seconds = 0.0;

  // [reduction] (SPEC §12): the grid, model and layers above are those of the reduced
  // model M_r (x_r = frame · z); the verifier simulates the full model stored here, and
  // users' points (initial states) are full states. Absent without a reduction.
  std::optional<ReductionRecord> reduction;

  // Verification settings from the problem file (defaults when absent).
  VerifySettings verify;
  std::optional<Eigen::VectorXd> initial_state;  // state frame
  std::optional<double> threshold;

  int num_layers() const { return static_cast<int>(epsilon.size()); }
  int num_states() const { return dfa.num_states; }
  std::int64_t num_cells() const { return centers.rows(); }
  int state_dim() const { return static_cast<int>(A.rows()); }
  std::int64_t index(int layer, int q, std::int64_t cell) const {
    return (static_cast<std::int64_t>(layer) * num_states() + q) * num_cells() + cell;
  }
  bool present(int layer, std::int64_t cell, int q) const {
    return cover[static_cast<size_t>(layer * num_cells() + cell)] &&
           state_present[static_cast<size_t>(layer * num_states() + q)];
  }
  // Π (common/model/cell_rule.hpp), grid frame; -1 outside the grid box or X.
  GridLattice lattice() const {
    return {static_cast<int>(cells.size()), grid_lower.data(), grid_upper.data(), widths.data(), cells.data(), inside.data()};
  }
  std::int64_t cell_of(const Eigen::VectorXd& z) const { return cell_index(lattice(), z.data()); }
  // The user's point of a cell centre: frame · centre, embedded as P x̂_r + c when reduced.
  Eigen::VectorXd cell_point(std::int64_t cell) const;
  int user_state_dim() const { return reduction ? reduction->model.full_dim() : state_dim(); }
  const Eigen::MatrixXd& gain(int from, int to) const { return F[static_cast<size_t>(from * num_layers() + to)]; }
};

// The start of a run from x0 (state frame), SPEC §6: x̂ = Π(x0), q̄0 = τ(q0, L(C x0)),
// and the best layer i with x0 − x̂ ∈ ε_i S (the relation's membership rule,
// common/spec/relation.hpp) that exists at (x̂, q̄0). With a reduction
// x0 is a full state: x_r0 = P⁺(x0 − c) takes x0's place on the grid, the letter comes
// from the full output C x0, and no layer applies unless (x_r0, x0) ∈ R_r.
struct InitialDecision {
  std::int64_t cell = -1;  // -1: x0 outside X (bound 0)
  int dfa_state = -1;      // q̄0
  int layer = -1;          // -1: no layer applies (bound 0) or q̄0 accepting (bound 1)
  double lower_bound = 0.0;
  // The same start's bound within table.horizon steps (PolicyTable::horizon_value at the same
  // layer); lower_bound itself when the file has none (horizon 0).
  double horizon_bound = 0.0;
  int input = -1;          // first abstract input index (-1 when none)
};
InitialDecision initial_decision(const PolicyTable& table, const Eigen::VectorXd& x0);

// The headline of a policy, as `mlsr synth` and `mlsr run` report it: the largest
// guaranteed bound over the cell centres and, when the problem names x0, the
// initial decision there and whether its bound meets the problem's threshold.
struct PolicySummary {
  double max_initial_lower_bound = 0.0;
  double mean_initial_lower_bound = 0.0;  // over the cell centres inside X (0 if none)
  std::optional<InitialDecision> at_initial_state;
  std::optional<bool> threshold_met;  // when x0 and a threshold are given
};
PolicySummary summarize_policy(const PolicyTable& table);

// The root attribute `format` of a policy file.
inline constexpr const char* policy_file_format = "mlsr-policy-1";

// Writes atomically (temporary file + rename). Throws Error.
void write_policy_file(const std::string& path, const PolicyTable& table);
// Reads a policy file as untrusted input: throws Error (bad input) naming the file and
// "damaged" when its seal does not match (common/files/hdf5_seal.hpp, checked before HDF5
// parses it), or naming the dataset and what was expected for a file that is not a
// valid mlsr policy: each dataset's type and shape, and its values (finite; probabilities
// in [0, 1]; indices in range; ε strictly decreasing; D symmetric positive definite with
// CᵀC ⪯ D, the relation's output condition in common/spec/relation.hpp; λ_ij in [0, (ε_j/ε_i)²]), common/hdf5_input.hpp.
// Not checked: that the values are those a synthesis would compute (e.g. that
// /grid/centers are the centres of the grid's cells).
PolicyTable read_policy_file(const std::string& path);

}  // namespace mlsr
