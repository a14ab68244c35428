// The [reduction] table of a problem file (SPEC §12; docs/reduction.md), as read: its own
// header so that the problem (common/spec/problem.hpp) holds it without the reduction's
// functions, which read the problem (common/reduction/reduction.hpp).
#pragma once

#include <optional>

#include <Eigen/Dense>

#include "common/spec/relation.hpp"

namespace mlsr {

// The [reduction] table as read from the problem file.
struct ReductionSpec {
  std::optional<Eigen::MatrixXd> projection;  // P, n×r
  int dimension = 0;                          // r when projection is absent
  std::optional<Eigen::VectorXd> offset;      // c
  double truncation = 1e-4;                   // δ_r budget of the truncated Gaussian
  // The largest |K_r,k e| over R_r as a share of U's half-width (an LMI constraint that
  // trades ε_r for room inside U; docs/reduction.md). In (0, 1].
  double interface_share = 0.5;
  // The largest grid-layer ε the relation's box of x_r covers (the box is enlarged by that
  // layer's ellipsoid); default: layer 1's ε. Lets one quantification serve every layer set
  // with ε_1 ≤ cover_epsilon ([layers_auto], docs/reduction.md).
  std::optional<double> cover_epsilon;
  // The shape of R_r's unit error set (SPEC §15): "ellipsoid" (default, eᵀ D_r e ≤ ε_r²) or
  // "box" (|e_k| ≤ ε_r w_k, quantified by one LP; docs/reduction.md).
  RelationShape shape = RelationShape::ellipsoid;
};

}  // namespace mlsr
