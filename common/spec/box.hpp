// Axis-aligned closed box [lower, upper] ⊂ ℝ^d, the shape of state spaces,
// input sets, regions, covers and switching-rule regions (SPEC §10).
#pragma once

#include <Eigen/Dense>

namespace mlsr {

struct Box {
  Eigen::VectorXd lower;
  Eigen::VectorXd upper;

  int dim() const { return static_cast<int>(lower.size()); }
  // Closed membership: lower ≤ p ≤ upper componentwise.
  bool contains(const Eigen::VectorXd& p) const {
    return (p.array() >= lower.array()).all() && (p.array() <= upper.array()).all();
  }
};

}  // namespace mlsr
