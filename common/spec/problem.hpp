// A problem as read from its TOML file (SPEC §10), validated, in the user's
// coordinates and units. Nothing here is normalised or discretised yet: see
// model.hpp (noise normalisation, grid frame) and grid.hpp / abstraction.hpp.
//
// Layer and DFA indices are 0-based in this struct (the file is 1-based).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/spec/box.hpp"
#include "common/spec/reduction_spec.hpp"
#include "common/spec/relation.hpp"

namespace mlsr {

// x⁺ = A x + B u + offset + Bw w, y = C x, w ~ N(noise_mean, noise_cov).
struct ModelSpec {
  Eigen::MatrixXd A, B, C, Bw;
  Eigen::VectorXd offset;      // a, default 0
  Eigen::VectorXd noise_mean;  // μ, default 0
  Eigen::MatrixXd noise_cov;   // Σ, default I, symmetric positive definite
};

struct Region {
  std::string name;  // an atomic proposition of the formula
  Box box;           // closed box in output space ℝ^q
};

enum class LayerDfaStates { all, self_loop };

struct LayerSpec {
  double epsilon = 0.0;      // ε_i > 0, strictly decreasing over layers
  std::optional<Box> cover;  // cells whose centre lies in the box (state space); none = all
  LayerDfaStates dfa_states = LayerDfaStates::all;
};

// [layers_auto] (SPEC §13): the layers are chosen by the search of
// synth/search/layer_search.hpp instead of being listed. count 0 means "auto" (1 to
// max_auto_layers, as many as pay off).
enum class LayerObjective { initial_state, mean };
struct LayersAuto {
  static constexpr int max_auto_layers = 4;
  int count = 2;  // 1..max_auto_layers, or 0 = "auto"
  LayerObjective objective = LayerObjective::initial_state;
  double budget_seconds = 60.0;  // wall-clock budget of the search, > 0
  // The most layers the search tries (and sizes its abstraction and memory checks for).
  int most_layers() const { return count == 0 ? max_auto_layers : count; }
};

enum class SwitchingMode { optimal, fixed };

// A fixed switching rule: in layer `from`, at cells whose centre lies in
// `region` (none = everywhere), switch to layer `to`. First matching rule wins.
struct SwitchingRule {
  int from = 0;
  int to = 0;
  std::optional<Box> region;
};

struct VerifySettings {
  std::int64_t samples = 2000;
  std::int64_t horizon = 1000;
  // The synthesis states the stored policy's bound within `horizon` steps (synth/dp/horizon_bound.hpp);
  // false skips it (fewer sweeps; `mlsr verify` then judges against the bound on "eventually").
  bool horizon_bound = true;
  std::uint64_t seed = 1;
  double confidence = 0.99;
  // Empty = every cell centre ("cells"); otherwise these points (state space).
  std::vector<Eigen::VectorXd> initial_states;
};

// [interface] (SPEC §15): u = û + K_ij (x − x̂). none: K = 0 (u = û, the default); given: one K
// (m×n, state frame) for every pair; optimised: K_ij a variable of each pair's quantification.
// With feedback, margin (per input axis, > 0, below half the input range) is reserved: Û is
// the grid on [lower + margin, upper − margin] and every pair keeps max_{e ∈ ε_i S} |(K e)_m| ≤ margin_m.
enum class FeedbackMode { none, optimised, given };
struct InterfaceSpec {
  FeedbackMode feedback = FeedbackMode::none;
  std::optional<Eigen::MatrixXd> K;  // with given
  Eigen::VectorXd margin;            // with feedback (m), empty otherwise
  Box actuator;                      // with feedback: the [inputs] box U; Problem::input_space is then Û's box
  // feedback = "auto" (SPEC §16): none or optimised, chosen by the pipeline before any DP
  // (synth/pipeline/relation_choice.hpp); until then feedback is none, input_space stays U and
  // margin is the given one (empty: the choice tries its own margins).
  bool feedback_auto = false;
};

// block: the exact masses per block of coupled coordinates (block_abstraction.hpp); appended
// last so that the other values keep their numbers.
enum class AbstractionMethod { exact, separable, snapped, automatic, block };

// abstraction.separable_threshold: the factors the separable mode keeps on axis d are
// ≥ tolerance / Π_{e≠d} peak_e (scaled: a superset of the exact mode's entries, fewer
// factors) or ≥ tolerance (more factors, more kept mass; docs/abstraction-modes.md).
enum class SeparableThreshold { scaled, tolerance };

struct Problem {
  std::string name;         // `name` or the file stem
  std::string source_path;  // as given ("<string>" when parsed from text)
  std::string source_text;  // the TOML text, verbatim

  ModelSpec model;
  // [reduction] (SPEC §12): the grid, covers, D and switching regions are then in the
  // reduced coordinates x_r (grid_dim() = r); model, initial_state and the verifier's
  // initial states stay in the full state.
  std::optional<ReductionSpec> reduction;

  Box state_space;         // X (of x_r when reduced)
  std::vector<int> cells;  // per dimension, ≥ 1

  Box input_space;                // U
  std::vector<int> input_points;  // per input dimension, ≥ 1 (1 → the midpoint)

  double truncation_tolerance = 1e-9;
  AbstractionMethod abstraction_method = AbstractionMethod::automatic;
  SeparableThreshold separable_threshold = SeparableThreshold::tolerance;
  bool auto_block = true;  // abstraction.auto_block: false forbids auto to pick the block mode

  std::string formula;
  std::vector<Region> regions;  // sorted by name: region k is atom bit k

  std::vector<LayerSpec> layers;          // ≥ 1, or empty when layers_auto is given
  std::optional<LayersAuto> layers_auto;  // [layers_auto] instead of [[layers]]

  std::optional<Eigen::MatrixXd> D;               // fixed weighting matrix
  // [similarity] shape and box (SPEC §15): the grid layers' unit error set S; a given box
  // w > 0 (state frame; none = computed, docs/similarity.md), only with shape = "box".
  RelationShape similarity_shape = RelationShape::ellipsoid;
  // shape = "auto" (SPEC §16): the pipeline chooses the shape before any DP
  // (synth/pipeline/relation_choice.hpp); until then similarity_shape is the default.
  bool similarity_shape_auto = false;
  std::optional<Eigen::VectorXd> similarity_box;
  std::optional<Eigen::MatrixXd> delta_override;  // L×L in [0, 1]
  int lambda_grid = 100;

  InterfaceSpec interface;  // [interface]

  SwitchingMode switching_mode = SwitchingMode::optimal;
  std::vector<SwitchingRule> switching_rules;

  double synthesis_tolerance = 1e-6;
  std::int64_t max_iterations = 10000;
  bool gauss_seidel = false;  // synthesis.sweep = "gauss-seidel" (exact mode; the fast modes sweep by input)
  // synthesis.progress_slack η (docs/solver.md, "Steps to acceptance"): after the bound's DP,
  // each slot keeps the actions within η of its Bellman optimum and the one with the fewest
  // expected steps to acceptance is stored; the stored policy is evaluated again and that value
  // is the bound. 0: today's policy and values, bit for bit.
  double progress_slack = 0.0;  // off by default (docs/solver.md: its cost and gain as measured)
  std::optional<Eigen::VectorXd> initial_state;
  std::optional<double> threshold;

  VerifySettings verify;

  int state_dim() const { return static_cast<int>(model.A.rows()); }
  int grid_dim() const {
    if (!reduction) return state_dim();
    return reduction->projection ? static_cast<int>(reduction->projection->cols()) : reduction->dimension;
  }
  int input_dim() const { return static_cast<int>(model.B.cols()); }
  int output_dim() const { return static_cast<int>(model.C.rows()); }
  int noise_dim() const { return static_cast<int>(model.Bw.cols()); }
  int num_layers() const { return static_cast<int>(layers.size()); }
  std::vector<std::string> atom_names() const;
};

// Reads and validates a problem file. Throws Error (bad_input) naming the
// file, line, key, the value and what is accepted.
Problem load_problem(const std::string& path);
Problem parse_problem(const std::string& text, const std::string& source_path = "<string>");

}  // namespace mlsr
