// Π is one rule (common/model/cell_rule.hpp): lattice_cell against a brute-force oracle
// over the floating-point edges lower + width·k, and Grid::cell_of,
// PolicyTable::cell_of (in memory and read back from the policy file),
// GridModel::project (index and centre) and the snapped abstraction's targets
// giving the same cell for random points, exact cell edges, their neighbours one
// ulp away, the box boundary and points outside, on a rotated grid.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/model/cell_rule.hpp"
#include "common/model/grid.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/grid_model.hpp"

namespace mlsr {
namespace {

// The cell holding z by definition: inside [lower, upper] the k in 0 … cells−1 with
// e_k ≤ z < e_{k+1} (the last cell closed above), by scanning all edges; outside,
// only the side matters (below: negative, above or NaN: ≥ cells).
std::int64_t oracle_cell(double z, const GridAxis& a) {
  if (!(z >= a.lower && z <= a.upper)) return z < a.lower ? -1 : a.cells;
  std::int64_t k = 0;
  for (int e = 1; e < a.cells; ++e)
    if (z >= a.lower + a.width * e) k = e;
  return k;
}

// Points along one axis that test the rule: every edge, one ulp either side of it,
// the box boundary and beyond, random points, NaN and huge values.
std::vector<double> probe_points(const GridAxis& a, std::mt19937_64& rng, int random_points) {
  std::vector<double> z;
  const double inf = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= a.cells + 1; ++k) {
    const double e = a.lower + a.width * k;
    z.insert(z.end(), {e, std::nextafter(e, -inf), std::nextafter(e, inf)});
  }
  z.insert(z.end(), {a.lower, a.upper, std::nextafter(a.upper, inf), std::nextafter(a.upper, -inf),
                     std::nextafter(a.lower, -inf), a.lower - 3.7 * a.width, a.upper + 5.2 * a.width, 1e300, -1e300,
                     std::numeric_limits<double>::quiet_NaN()});
  std::uniform_real_distribution<double> u(a.lower - 2 * a.width, a.upper + 2 * a.width);
  for (int k = 0; k < random_points; ++k) z.push_back(u(rng));
  return z;
}

TEST(CellRule, LatticeCellMatchesTheBruteForceOracle) {
  std::mt19937_64 rng(11);
  // Awkward widths: the division (z − lower)/width rounds across edges for some of them.
  const std::vector<GridAxis> axes = {
      {-10.0, 10.0, 0.1, 200}, {0.0, 1.0, 1.0 / 3.0, 3}, {-3.3, 7.7, 11.0 / 7.0, 7}, {1e-3, 2e-3, 1e-3 / 9.0, 9}};
  int checked = 0;
  for (const GridAxis& a : axes)
    for (const double z : probe_points(a, rng, 2000)) {
      const std::int64_t k = lattice_cell(z, a), want = oracle_cell(z, a);
      if (want >= 0 && want < a.cells) {
        ASSERT_EQ(k, want) << "z = " << z << " on [" << a.lower << ", " << a.upper << "]";
      } else if (want < 0) {
        ASSERT_LT(k, 0) << "z = " << z;
      } else {
        ASSERT_GE(k, a.cells) << "z = " << z;
      }
      // Outside the box the lattice index is still ⌊(z − lower)/width⌋ up to one cell.
      if (std::isfinite(z) && std::abs(z) < 1e6) {
        ASSERT_LE(std::abs(static_cast<double>(k) - std::floor((z - a.lower) / a.width)), 1.0) << z;
      }
      ++checked;
    }
  EXPECT_GT(checked, 8000);
}

// A small rotated problem (non-diagonal noise covariance): cells outside X exist.
Problem rotated_problem(const std::string& method) {
  const std::string text = R"([model]
A = [[0.8, 0.25], [-0.15, 0.75]]
B = [[0.6, 0.0], [0.1, 0.5]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.5, 0.2], [0.1, 0.4]]
offset = [0.05, 0.0]
[state_space]
lower = [-3.0, -2.0]
upper = [3.0, 2.5]
cells = [13, 11]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [3, 3]
[abstraction]
method = ")" + method + R"("
[spec]
formula = "!b U a"
[spec.regions.a]
lower = [1.0, -0.5]
upper = [2.5, 1.0]
[spec.regions.b]
lower = [-1.0, 1.2]
upper = [0.5, 2.5]
[[layers]]
epsilon = 2.0
)";
  return parse_problem(text, "cell_rule_" + method + ".toml");
}

TEST(CellRule, GridPolicyTableVerifierAndSnappedTargetsAgree) {
  const Synthesis s = synthesize(rotated_problem("snapped"));
  ASSERT_TRUE(s.model.rotated);
  const Grid& grid = s.grid;
  const PolicyTable table = make_policy_table(s);
  const std::string dir = test::make_temp_dir("cell_rule");
  write_policy_file(dir + "/p.h5", table);
  const PolicyTable read = read_policy_file(dir + "/p.h5");
  const GridModel model(read);
  ASSERT_TRUE(model.snapped);

  // Probe points: the cross product of the per-axis probes (edges, ulps, boundary,
  // outside) plus random points in and around the box.
  std::mt19937_64 rng(3);
  const std::vector<double> p0 = probe_points(grid.axis(0), rng, 40), p1 = probe_points(grid.axis(1), rng, 40);
  int inside = 0, outside = 0, not_in_x = 0;
  for (const double a : p0)
    for (const double b : p1) {
      const Eigen::Vector2d z(a, b);
      const std::int64_t c = grid.cell_of(z);
      ASSERT_EQ(table.cell_of(z), c) << z.transpose();
      ASSERT_EQ(read.cell_of(z), c) << z.transpose();
      double centre[2];
      ASSERT_EQ(model.project(z.data(), centre), c) << z.transpose();
      if (c >= 0) {
        ++inside;
        ASSERT_EQ(centre[0], grid.center(c)(0));
        ASSERT_EQ(centre[1], grid.center(c)(1));
      } else {
        const std::int64_t k0 = lattice_cell(a, grid.axis(0)), k1 = lattice_cell(b, grid.axis(1));
        const bool in_box = k0 >= 0 && k0 < grid.cells[0] && k1 >= 0 && k1 < grid.cells[1];
        (in_box ? not_in_x : outside)++;
      }
    }
  EXPECT_GT(inside, 1000);
  EXPECT_GT(outside, 1000);
  EXPECT_GT(not_in_x, 10);  // rotated: cells of the bounding box whose centre is not in X

  // The snapped abstraction's target of (x̂, û) is the lattice cell of A x̂ + B û + a.
  ASSERT_EQ(s.choice.method, AbstractionMethod::snapped);
  const SnappedAbstraction& sn = s.snapped();
  const Eigen::MatrixXd drives = (s.inputs * s.model.B.transpose()).rowwise() + s.model.offset.transpose();
  const Eigen::MatrixXd moved = grid.centers() * s.model.A.transpose();
  int targets = 0;
  for (std::int64_t cell = 0; cell < grid.num_cells; ++cell) {
    if (!grid.inside[static_cast<size_t>(cell)]) continue;
    for (Eigen::Index u = 0; u < s.inputs.rows(); ++u) {
      const std::int32_t t = sn.target[static_cast<size_t>(cell * s.inputs.rows() + u)];
      if (t < 0) continue;
      const Eigen::Vector2d nominal = moved.row(cell).transpose() + drives.row(u).transpose();
      for (int d = 0; d < 2; ++d) {
        const std::int64_t k = (t / sn.extended_strides[static_cast<size_t>(d)]) % sn.extended_cells[static_cast<size_t>(d)] +
                               sn.extended_first[static_cast<size_t>(d)];
        ASSERT_EQ(k, lattice_cell(nominal(d), grid.axis(d))) << "cell " << cell << " input " << u << " axis " << d;
      }
      double centre[2];
      const std::int64_t c = model.project(nominal.data(), centre);
      ASSERT_EQ(c, grid.cell_of(nominal));
      ++targets;
    }
  }
  EXPECT_GT(targets, 100);
}

}  // namespace
}  // namespace mlsr
