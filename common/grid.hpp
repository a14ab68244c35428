// The uniform grid of the abstraction (SPEC §3), in grid-frame coordinates.
//
// Cells are numbered in C order over the per-dimension indices (the last
// dimension varies fastest). Representative points are cell centres. When the
// model is rotated, the grid covers the bounding box of X in the grid frame,
// and a cell whose centre (mapped back to the state frame) lies outside X is
// not `inside`: mass that reaches it counts as leaving X.
// Deviation set B = {Π(z) − z} = box [−g/2, g/2] with g = widths.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "common/box.hpp"
#include "common/model.hpp"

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
  // Index of the cell containing z (half-open cells, the upper face closed on
  // the last cell), or -1 when z is outside the grid box or its cell is not inside.
  std::int64_t cell_of(const Eigen::VectorXd& z) const;
  // The 2ⁿ vertices of B as columns (n × 2ⁿ).
  Eigen::MatrixXd deviation_vertices() const;
};

// Index along one axis of the cell holding coordinate z, with the same edges
// lower + width·k as the abstraction's cell masses: cell k = [edge_k, edge_k+1),
// the last cell closed above. z must lie in [lower, lower + width·cells].
inline std::int64_t axis_cell(double z, double lower, double width, int cells) {
  auto k = static_cast<std::int64_t>(std::floor((z - lower) / width));
  // The division can round across an edge; settle k against the edges themselves.
  if (k > 0 && z < lower + width * static_cast<double>(k)) --k;
  if (k + 1 < cells && z >= lower + width * static_cast<double>(k + 1)) ++k;
  return std::clamp<std::int64_t>(k, 0, cells - 1);
}

// Index of the lattice cell holding z along one axis, on the infinite lattice
// lower + width·k (k may be negative or ≥ cells): inside the grid interval it is
// axis_cell (the last cell closed above), outside it is ⌊(z − lower)/width⌋.
// The verifier's Π and the snapped abstraction both use it. NaN gives cells.
inline std::int64_t lattice_cell(double z, double lower, double width, int cells) {
  const double s = (z - lower) / width;
  if (s >= 0.0 && s <= static_cast<double>(cells)) return axis_cell(z, lower, width, cells);
  if (!(s == s)) return cells;
  return static_cast<std::int64_t>(std::max(-9.0e18, std::min(9.0e18, std::floor(s))));
}

// Grid for the problem's X and cell counts in the model's frame.
Grid make_grid(const Problem& problem, const LinearModel& model);

// Û: the grid of input points (inputs × m), end points included, C order.
Eigen::MatrixXd make_input_points(const Box& input_space, const std::vector<int>& points);

}  // namespace mlsr
