// Π, the one cell rule of the grid (SPEC §3): which cell holds a point z (grid
// frame). Grid::cell_of, PolicyTable::cell_of, the verifier's GridModel::project
// and the snapped abstraction's targets all call these functions, so the
// abstraction, the policy file, the query command and the verifier agree on every
// point, cell edges and the box boundary included.
//
// Along one axis the lattice edges are e_k = lower + width·k (k ∈ ℤ), the same
// expressions over which the abstraction integrates the Gaussian (axis_masses.hpp).
// The grid box is [lower, upper] with upper the grid's stored upper bound
// (= e_cells up to rounding; for an unrotated grid exactly the bound of X, so a
// point of X is never outside the grid):
//   lattice_cell  k with z ∈ [e_k, e_{k+1}); inside the box clamped to 0 … cells−1
//                 (the last cell closed above at upper); below lower a k ≤ −1,
//                 above upper a k ≥ cells; NaN gives cells (outside).
//   cell_index    the C-order index (last axis fastest) of the cell holding z, or −1
//                 when z is outside the box on some axis or its cell is not inside X;
//                 optionally writes the lattice centre e_k + width/2 per axis
//                 (defined outside the box too, so x − Π(x) ∈ B everywhere; NaN for NaN).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace mlsr {

// One axis of the grid: edges lower + width·k, the box [lower, upper], cells cells.
struct GridAxis {
  double lower = 0.0, upper = 0.0, width = 1.0;
  int cells = 1;
};

inline std::int64_t lattice_cell(double z, const GridAxis& axis) {
  if (z >= axis.lower && z <= axis.upper) {
    auto k = static_cast<std::int64_t>(std::floor((z - axis.lower) / axis.width));
    // The division can round across an edge; settle k against the edges themselves.
    if (k > 0 && z < axis.lower + axis.width * static_cast<double>(k)) --k;
    if (k + 1 < axis.cells && z >= axis.lower + axis.width * static_cast<double>(k + 1)) ++k;
    return std::clamp<std::int64_t>(k, 0, axis.cells - 1);
  }
  if (!(z == z)) return axis.cells;
  const double s = std::max(-9.0e18, std::min(9.0e18, std::floor((z - axis.lower) / axis.width)));
  const auto k = static_cast<std::int64_t>(s);
  return z < axis.lower ? std::min<std::int64_t>(k, -1) : std::max<std::int64_t>(k, axis.cells);
}

inline double lattice_center(std::int64_t k, const GridAxis& axis) {
  return axis.lower + (static_cast<double>(k) + 0.5) * axis.width;
}

// The grid as flat arrays of n axes (no ownership): lower, upper, widths and
// cells per axis, inside per cell (C order).
struct GridLattice {
  int n = 0;
  const double* lower = nullptr;
  const double* upper = nullptr;
  const double* widths = nullptr;
  const int* cells = nullptr;
  const std::uint8_t* inside = nullptr;

  GridAxis axis(int d) const { return {lower[d], upper[d], widths[d], cells[d]}; }
};

// center may be null, or alias z.
inline std::int64_t cell_index(const GridLattice& grid, const double* z, double* center = nullptr) {
  std::int64_t index = 0;
  bool in_box = true;
  for (int d = 0; d < grid.n; ++d) {
    const GridAxis axis = grid.axis(d);
    const std::int64_t k = lattice_cell(z[d], axis);
    if (center) center[d] = z[d] == z[d] ? lattice_center(k, axis) : z[d];  // NaN stays visible
    in_box = in_box && k >= 0 && k < axis.cells;
    if (in_box) index = index * axis.cells + k;
  }
  if (!in_box) return -1;
  return grid.inside[index] ? index : -1;
}

}  // namespace mlsr
