// The model, grid and labels of a PolicyTable in flat arrays for the verifier's hot
// loop (SPEC §2–§4, §8). All vectors are in the grid frame z = Rᵀ x; matrices are
// column-major (Eigen's layout). Nothing here allocates after construction, except
// letter() for outputs of more than 16 dimensions (its C z buffer).
//
// - successor(z, u, w, out):   out = A z + B û_u + a + Bw w   (u = abstract input index);
//   successor_at(z, u, w, out): the same with an applied input vector u.
// - project(z, center):        Π on the grid's lattice (common/model/cell_rule.hpp, the rule
//                              of Grid::cell_of and PolicyTable::cell_of): writes the
//                              centre of the lattice cell of z (defined everywhere, so
//                              that the error x − Π(z) ∈ B also for points outside X)
//                              and returns the cell index, or -1 when z is outside the
//                              grid box or in a cell that is not inside X.
// - abstract_successor(z, u, w, out): the point M̂ rounds to its next cell:
//                              A z + B û_u + a + Bw w (exact and separable abstractions) or
//                              Π(A z + B û_u + a) + Bw w (snapped: the nominal point is
//                              snapped to its lattice centre first), SPEC §8 and
//                              docs/abstraction-modes.md.
// - letter(z):                 L(C z), bit k ↔ region k (closed boxes).
// - distance_squared(e):       ‖e‖²_S of the layers' relation (eᵀ D e, or max_k (e_k/w_k)²
//                              for a box; common/spec/relation.hpp).
#pragma once

#include <cstdint>
#include <vector>

#include "common/model/cell_rule.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/relation.hpp"

namespace mlsr {

struct GridModel {
  int n = 0, m = 0, p = 0, q = 0;
  std::vector<double> A, Bw, C;  // n×n, n×p, q×n (column-major)
  std::vector<double> B, offset; // n×m (column-major), n: for an applied input u (successor_at)
  ErrorSet relation;             // the grid layers' unit error set S
  std::vector<double> drift;        // inputs × n: B û + a per abstract input (row = input)
  std::vector<double> lower, upper, widths;
  std::vector<int> cells;
  std::vector<std::uint8_t> inside;
  bool snapped = false;  // the policy's abstraction_method is "snapped"
  int num_regions = 0;
  std::vector<double> region_lower, region_upper;  // num_regions × q (row-major)

  explicit GridModel(const PolicyTable& table);
  GridModel() = default;

  void successor(const double* z, int input, const double* w, double* out) const;
  // out = A z + B u + a + Bw w for an applied input u (m), e.g. û + K (z − ẑ) of the interface.
  void successor_at(const double* z, const double* u, const double* w, double* out) const;
  std::int64_t project(const double* z, double* center) const {  // center may alias z
    return cell_index({n, lower.data(), upper.data(), widths.data(), cells.data(), inside.data()}, z, center);
  }
  void abstract_successor(const double* z, int input, const double* w, double* out) const;
  std::uint32_t letter(const double* z) const;
  double distance_squared(const double* e) const { return gauge_squared(relation, e); }
};

}  // namespace mlsr
