// R_r quantified next to the grid layers and composed with them, as `mlsr quantify` and
// `mlsr.quantify` report it (SPEC §12, §15; the synthesis composes through the same
// composed_output_set / composed_delta of common/reduction/reduction.hpp).
//
// Input: the full problem (with [reduction]), its ReducedSetup, the grid's model and the grid
// layers' similarity (on M_r), and optionally a δ_r budget replacing reduction.truncation.
// Output: R_r (ε_r, δ_r, shape, D_r or w_r, K_r; certified by check_reduced_relation), the box
// U_r of u_r (U shrunk by the interface) and Û's box (U_r less the grid interface's margin), and per layer the composed output set (ε-labels) and the
// composed per-step failure δ_ij + δ_r. Errors as quantify_reduction / interface_input_box.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Dense>

#include "common/reduction/reduction.hpp"
#include "common/spec/relation.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {

struct ReductionQuantification {
  ReducedRelation relation;
  Box interface_inputs;  // U_r: the box of u_r (U shrunk by |Q x_r + K_r e|)
  Box grid_inputs;       // Û's box: U_r, shrunk by the grid interface's margin when there is one
  Eigen::MatrixXd composed_delta;          // L×L, min(1, δ_ij + δ_r)
  std::vector<OutputSet> composed_outputs;  // per layer: C_r(ε_i S) ⊕ C(ε_r S_r)
  double seconds = 0.0;
};

ReductionQuantification quantify_and_compose(const Problem& full_problem, const ReducedSetup& reduced,
                                             const LinearModel& grid_model, const LayerSimilarity& layers,
                                             const std::vector<double>& epsilon,
                                             std::optional<double> truncation_budget = std::nullopt);

}  // namespace mlsr
