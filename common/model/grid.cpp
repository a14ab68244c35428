#include "common/model/grid.hpp"

#include <cmath>
#include <limits>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr {

Eigen::VectorXd Grid::center(std::int64_t cell) const {
  Eigen::VectorXd c(dim());
  for (int d = 0; d < dim(); ++d) {
    const std::int64_t k = (cell / strides[d]) % cells[d];
    c(d) = lower(d) + (static_cast<double>(k) + 0.5) * widths(d);
  }
  return c;
}

Eigen::MatrixXd Grid::centers() const {
  Eigen::MatrixXd all(num_cells, dim());
  for (std::int64_t cell = 0; cell < num_cells; ++cell) all.row(cell) = center(cell).transpose();
  return all;
}

Eigen::MatrixXd Grid::deviation_vertices() const {
  const int n = dim();
  Eigen::MatrixXd v(n, 1 << n);
  for (int k = 0; k < (1 << n); ++k)
    for (int d = 0; d < n; ++d) v(d, k) = ((k >> d) & 1 ? 0.5 : -0.5) * widths(d);
  return v;
}

Grid make_grid(const Problem& problem, const LinearModel& model) {
  const int n = problem.state_dim();
  Grid g;
  g.cells = problem.cells;
  if (!model.rotated) {
    g.lower = problem.state_space.lower;
    g.upper = problem.state_space.upper;
  } else {
    // Bounding box in the grid frame of the 2ⁿ corners of X.
    g.lower = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
    g.upper = -g.lower;
    for (int k = 0; k < (1 << n); ++k) {
      Eigen::VectorXd corner(n);
      for (int d = 0; d < n; ++d)
        corner(d) = (k >> d) & 1 ? problem.state_space.upper(d) : problem.state_space.lower(d);
      const Eigen::VectorXd z = model.to_grid_frame(corner);
      g.lower = g.lower.cwiseMin(z);
      g.upper = g.upper.cwiseMax(z);
    }
  }
  g.widths = (g.upper - g.lower).array() / Eigen::Map<const Eigen::VectorXi>(g.cells.data(), n).cast<double>().array();
  g.strides.assign(n, 1);
  g.num_cells = 1;
  for (int d = n - 1; d >= 0; --d) {
    g.strides[d] = g.num_cells;
    if (g.num_cells > std::numeric_limits<std::int32_t>::max() / g.cells[d]) {
      std::ostringstream s;
      double product = 1.0;
      s << "state_space.cells = [";
      for (int k = 0; k < n; ++k) {
        s << (k ? ", " : "") << g.cells[k];
        product *= g.cells[k];
      }
      s << "]: the grid would have " << product << " cells in " << n << " dimensions, above the "
        << std::numeric_limits<std::int32_t>::max()
        << " cells a grid can index. What would work: a coarser grid (fewer cells per dimension), or a "
           "[reduction] section (SPEC §12) that grids a reduced model of fewer dimensions";
      throw Error(s.str());
    }
    g.num_cells *= g.cells[d];
  }
  g.inside.assign(static_cast<size_t>(g.num_cells), 1);
  if (model.rotated) {
    for (std::int64_t cell = 0; cell < g.num_cells; ++cell)
      g.inside[static_cast<size_t>(cell)] = problem.state_space.contains(model.to_state_frame(g.center(cell)));
  }
  return g;
}

Eigen::MatrixXd make_input_points(const Box& input_space, const std::vector<int>& points) {
  const int m = input_space.dim();
  std::int64_t count = 1;
  for (int p : points) count *= p;
  Eigen::MatrixXd u(count, m);
  for (std::int64_t k = 0; k < count; ++k) {
    std::int64_t rest = k;
    for (int d = m - 1; d >= 0; --d) {
      const int i = static_cast<int>(rest % points[d]);
      rest /= points[d];
      u(k, d) = points[d] == 1 ? 0.5 * (input_space.lower(d) + input_space.upper(d))
                               : input_space.lower(d) + (input_space.upper(d) - input_space.lower(d)) * i / (points[d] - 1);
    }
  }
  return u;
}

}  // namespace mlsr
