// The uniform grid of the abstraction (SPEC §3), in grid-frame coordinates.
//
// Cells are numbered in C order over the per-dimension indices (the last
// dimension varies fastest). Representative points are cell centres. When the
// model is rotated, the grid covers the bounding box of X in the grid frame,
// and a cell whose centre (mapped back to the state frame) lies outside X is
// not `inside`: mass that reaches it counts as leaving X.
// Π, the cell holding a point, is common/model/cell_rule.hpp (the one rule of the grid, the
// policy table and the verifier). Deviation set of the exact and separable abstractions
// B = {Π(z) − z} = box [−g/2, g/2] with g = widths; the snapped abstraction's is
// box [−g, g] (snapped_abstraction.hpp).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "common/spec/box.hpp"
#include "common/model/cell_rule.hpp"
#include "common/model/model.hpp"

namespace mlsr {

struct Grid {
  Eigen::VectorXd lower, upper;  // grid-frame bounding box
  std::vector<int> cells;        // per dimension
  Eigen::VectorXd widths;        // g
  std::vector<std::uint8_t> inside;  // per cell: 1 when its centre lies in X
  std::vector<std::int64_t> strides;  // C order
  std::int64_t num_cells = 0;

  int dim() const { return static_cast<int>(cells.size()); }
  Eigen::VectorXd center(std::int64_t cell) const;
  // All centres, num_cells × n (grid frame).
  Eigen::MatrixXd centers() const;
  // Π (common/model/cell_rule.hpp): index of the cell containing z, or -1 when z is
  // outside the grid box or its cell is not inside.
  std::int64_t cell_of(const Eigen::VectorXd& z) const { return cell_index(lattice(), z.data()); }
  GridLattice lattice() const { return {dim(), lower.data(), upper.data(), widths.data(), cells.data(), inside.data()}; }
  GridAxis axis(int d) const { return lattice().axis(d); }
  // The 2ⁿ vertices of B as columns (n × 2ⁿ).
  Eigen::MatrixXd deviation_vertices() const;
};

// Grid for the problem's X and cell counts in the model's frame.
Grid make_grid(const Problem& problem, const LinearModel& model);

// Û: the grid of input points (inputs × m), end points included, C order.
Eigen::MatrixXd make_input_points(const Box& input_space, const std::vector<int>& points);

}  // namespace mlsr
