// The report of `mlsr quantify` (its layer table, not --sweep or --inverse-delta) and of
// `mlsr.quantify` (docs/python.md): the relation (D or the box's widths), δ_ij, r_ij, λ_ij, F_ij,
// the interface gains K_ij and margin, and with a [reduction] R_r and the composed numbers
// (SPEC §5, §12, §15). D, F and K are reported in the problem's state frame (D_x = R D_z Rᵀ,
// F_x = F_z Rᵀ with R the grid frame), so D can be pasted into the problem file. One struct,
// one JSON: the command line prints to_json(QuantifyReport) and Python converts it.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "common/abstraction/abstraction_choice.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/reduction_composition.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/relation/similarity.hpp"

namespace mlsr {

// What the quantification of a problem works on: the grid's problem and model (M_r with a
// [reduction]), its grid, the abstraction the synthesis would build (the deviation set depends
// on it) and the similarity input. The sweep and the inverse query of `mlsr quantify` start here too.
struct QuantifySetup {
  std::optional<ReducedSetup> reduced;
  Problem grid_problem;
  LinearModel model;
  Grid grid;
  AbstractionChoice choice;
  SimilarityInput input;
};

QuantifySetup quantify_setup(const Problem& full_problem);

// R_r next to the grid layers (SPEC §12), quantified and composed by the library.
struct ReductionReport {
  ReducedModel model;
  ReductionQuantification q;
  bool grid_interface = false;  // the grid layers have an interface: Û is U_r less its margin
};

struct QuantifyReport {
  std::string name;
  bool D_given = false, box_given = false;  // the problem gives D, or a box's w
  std::vector<double> epsilon;
  LayerSimilarity layers;   // grid frame
  Eigen::MatrixXd frame;    // R: the grid frame in the state frame
  Eigen::VectorXd margin;   // the interface's margin (with feedback)
  double seconds = 0.0;     // the grid layers' quantification
  std::optional<ReductionReport> reduction;
  // D in the state frame (empty for a box).
  Eigen::MatrixXd state_frame_D() const;
};

// Quantifies the problem's layers (and R_r); reduction_budget: with a [reduction], the smallest
// ε_r for this δ_r budget instead of reduction.truncation.
QuantifyReport quantify_report(const Problem& full_problem, const QuantifySetup& setup,
                               std::optional<double> reduction_budget = std::nullopt);

nlohmann::json to_json(const QuantifyReport& report);

}  // namespace mlsr
