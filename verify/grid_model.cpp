#include "verify/grid_model.hpp"

#include <cmath>

#include "common/core/error.hpp"

namespace mlsr {

namespace {

std::vector<double> flat(const Eigen::MatrixXd& m) { return {m.data(), m.data() + m.size()}; }

}  // namespace

GridModel::GridModel(const PolicyTable& t)
    : n(static_cast<int>(t.A.rows())),
      m(static_cast<int>(t.B.cols())),
      p(static_cast<int>(t.Bw.cols())),
      q(static_cast<int>(t.C.rows())),
      A(flat(t.A)),
      Bw(flat(t.Bw)),
      C(flat(t.C)),
      B(flat(t.B)),
      offset(t.offset.data(), t.offset.data() + t.offset.size()),
      relation(t.set),
      lower(t.grid_lower.data(), t.grid_lower.data() + t.grid_lower.size()),
      upper(t.grid_upper.data(), t.grid_upper.data() + t.grid_upper.size()),
      widths(t.widths.data(), t.widths.data() + t.widths.size()),
      inside(t.inside),
      snapped(t.abstraction_method == "snapped"),
      num_regions(static_cast<int>(t.regions.size())) {
  ensure(t.A.cols() == n && t.B.rows() == n && t.Bw.rows() == n && t.C.cols() == n && relation.dim() == n &&
             t.offset.size() == n && t.inputs.cols() == m && t.grid_lower.size() == n && t.grid_upper.size() == n &&
             t.widths.size() == n && static_cast<int>(t.cells.size()) == n,
         "GridModel: inconsistent dimensions in the policy table");
  drift.resize(static_cast<size_t>(t.inputs.rows() * n));
  for (Eigen::Index u = 0; u < t.inputs.rows(); ++u) {
    const Eigen::VectorXd d = t.B * t.inputs.row(u).transpose() + t.offset;
    for (int k = 0; k < n; ++k) drift[static_cast<size_t>(u * n + k)] = d(k);
  }
  cells.assign(t.cells.begin(), t.cells.end());
  for (const auto& r : t.regions) {
    ensure(r.box.lower.size() == q && r.box.upper.size() == q, "GridModel: region dimension differs from the output dimension");
    for (int k = 0; k < q; ++k) {
      region_lower.push_back(r.box.lower(k));
      region_upper.push_back(r.box.upper(k));
    }
  }
}

namespace {

// out = A z + drift (n × n column-major A).
void nominal_successor(int n, const double* A, const double* drift, const double* z, double* out) {
  for (int r = 0; r < n; ++r) out[r] = drift[r];
  for (int c = 0; c < n; ++c) {
    const double zc = z[c];
    const double* col = A + static_cast<std::ptrdiff_t>(c) * n;
    for (int r = 0; r < n; ++r) out[r] += col[r] * zc;
  }
}

// out += Bw w (n × p column-major Bw).
void add_noise(int n, int p, const double* Bw, const double* w, double* out) {
  for (int c = 0; c < p; ++c) {
    const double wc = w[c];
    const double* col = Bw + static_cast<std::ptrdiff_t>(c) * n;
    for (int r = 0; r < n; ++r) out[r] += col[r] * wc;
  }
}

}  // namespace

void GridModel::successor(const double* z, int input, const double* w, double* out) const {
  nominal_successor(n, A.data(), drift.data() + static_cast<std::ptrdiff_t>(input) * n, z, out);
  add_noise(n, p, Bw.data(), w, out);
}

void GridModel::successor_at(const double* z, const double* u, const double* w, double* out) const {
  nominal_successor(n, A.data(), offset.data(), z, out);
  for (int c = 0; c < m; ++c) {
    const double* col = B.data() + static_cast<std::ptrdiff_t>(c) * n;
    for (int r = 0; r < n; ++r) out[r] += col[r] * u[c];
  }
  add_noise(n, p, Bw.data(), w, out);
}

void GridModel::abstract_successor(const double* z, int input, const double* w, double* out) const {
  nominal_successor(n, A.data(), drift.data() + static_cast<std::ptrdiff_t>(input) * n, z, out);
  // Snapped: the nominal point's lattice centre first (defined outside the grid too).
  if (snapped) (void)project(out, out);
  add_noise(n, p, Bw.data(), w, out);
}

std::uint32_t GridModel::letter(const double* z) const {
  double y[16];
  double* out = y;
  std::vector<double> large;  // only for output dimensions above 16 (never in the hot loop of small models)
  if (q > 16) {
    large.resize(static_cast<size_t>(q));
    out = large.data();
  }
  for (int r = 0; r < q; ++r) out[r] = 0.0;
  for (int c = 0; c < n; ++c) {
    const double* col = C.data() + static_cast<std::ptrdiff_t>(c) * q;
    for (int r = 0; r < q; ++r) out[r] += col[r] * z[c];
  }
  std::uint32_t letter = 0;
  for (int k = 0; k < num_regions; ++k) {
    bool contains = true;
    for (int r = 0; r < q && contains; ++r) {
      const auto at = static_cast<size_t>(k * q + r);
      contains = out[r] >= region_lower[at] && out[r] <= region_upper[at];
    }
    if (contains) letter |= (1u << k);
  }
  return letter;
}

}  // namespace mlsr
