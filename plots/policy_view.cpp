#include "plots/policy_view.hpp"

#include <cmath>
#include <map>
#include <sstream>

namespace mlsr::plots {

Eigen::VectorXd state_center(const PolicyTable& table, std::int64_t cell) {
  return table.frame * table.centers.row(cell).transpose();
}

std::vector<RegionShape> region_shapes(const PolicyTable& table) {
  std::vector<RegionShape> shapes;
  const Eigen::MatrixXd Cx = table.C * table.frame.transpose();  // y = C z = C Rᵀ x
  const int n = table.state_dim();
  if (Cx.rows() != Cx.cols() || n > 2) return shapes;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(Cx);
  if (!lu.isInvertible()) return shapes;
  // With a reduction the grid's outputs are C_r x_r and y = C_r x_r + Cc (SPEC §12): the
  // pre-image of a region is that of the region shifted by −Cc.
  Eigen::VectorXd shift = Eigen::VectorXd::Zero(Cx.rows());
  if (table.reduction && table.reduction->model.output_offset.size() == Cx.rows())
    shift = table.reduction->model.output_offset;
  for (const auto& region : table.regions) {
    RegionShape s;
    s.name = region.name;
    const Eigen::VectorXd lo = region.box.lower - shift;
    const Eigen::VectorXd hi = region.box.upper - shift;
    if (n == 1) {
      double a = lu.solve(lo)(0), b = lu.solve(hi)(0);
      if (a > b) std::swap(a, b);
      s.corners = {Eigen::VectorXd::Constant(1, a), Eigen::VectorXd::Constant(1, b)};
    } else {
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector2d y((k == 1 || k == 2) ? hi(0) : lo(0), k >= 2 ? hi(1) : lo(1));
        s.corners.push_back(lu.solve(Eigen::VectorXd(y)));
      }
    }
    shapes.push_back(s);
  }
  return shapes;
}

std::string policy_label(const PolicyTable& table) {
  std::ostringstream s;
  s << table.problem_name << " (ε = ";
  for (int i = 0; i < table.num_layers(); ++i) s << (i ? ", " : "") << table.epsilon(i);
  s << ")";
  if (table.num_layers() > 1 && !table.optimised_switching) s << ", fixed switching";
  return s.str();
}

std::vector<int> active_states(const PolicyTable& table) {
  std::vector<int> q;
  for (int s = 0; s < table.num_states(); ++s)
    if (table.dfa.is_active(s)) q.push_back(s);
  return q;
}

int main_state(const PolicyTable& table) {
  std::map<int, std::int64_t> count;
  for (std::int64_t k = 0; k < table.num_cells(); ++k) {
    const int q = table.initial_dfa_state.empty() ? -1 : table.initial_dfa_state[static_cast<size_t>(k)];
    if (q >= 0 && table.dfa.is_active(q)) ++count[q];
  }
  int best = -1;
  std::int64_t most = 0;
  for (const auto& [q, c] : count)
    if (c > most) best = q, most = c;
  if (best >= 0) return best;
  const auto a = active_states(table);
  return a.empty() ? -1 : a.front();
}

bool axis_aligned(const PolicyTable& table) {
  return table.frame.isApprox(Eigen::MatrixXd::Identity(table.frame.rows(), table.frame.cols()), 1e-12);
}

}  // namespace mlsr::plots
