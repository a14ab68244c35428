// invariant_ellipsoid_at and invariant_ellipsoid_search. See invariant_ellipsoid.hpp.
#include "synth/lmi/invariant_ellipsoid.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "synth/lmi/golden_section.hpp"
#include "synth/lmi/sdp_solver.hpp"

namespace mlsr {
namespace {

constexpr double ellipsoid_bound = 1e3;  // X ⪯ κ I in normalised units

Eigen::MatrixXd symmetric_unit(Eigen::Index size, Eigen::Index i, Eigen::Index j) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(size, size);
  m(i, j) = 1.0;
  m(j, i) = 1.0;
  return m;
}


// The input excursion's blocks: max over the set of |K_i e| ≤ k_i is [[k_i², Y_i], [Y_iᵀ, X]] ⪰ 0
// (Y_i the i-th row of Y = K X), one block per input with a finite k_i.
void add_excursion_blocks(SdpProblem& problem, const InvariantEllipsoidProblem& m,
                          const std::vector<std::pair<Eigen::Index, Eigen::Index>>& x_entries, double margin) {
  const Eigen::Index n = m.A.rows(), mu = m.B.cols();
  const int num_x = static_cast<int>(x_entries.size());
  for (Eigen::Index i = 0; i < mu; ++i) {
    if (!std::isfinite(m.excursion(i))) continue;
    LmiBlock block;
    const Eigen::Index bs = n + 1;
    block.constant = Eigen::MatrixXd::Zero(bs, bs);
    block.constant(0, 0) = m.excursion(i) * m.excursion(i);
    for (int k = 0; k < num_x; ++k) {
      Eigen::MatrixXd term = Eigen::MatrixXd::Zero(bs, bs);
      term.bottomRightCorner(n, n) = symmetric_unit(n, x_entries[k].first, x_entries[k].second);
      block.terms.emplace_back(k, std::move(term));
    }
    for (Eigen::Index l = 0; l < n; ++l) {
      Eigen::MatrixXd term = Eigen::MatrixXd::Zero(bs, bs);
      term(0, 1 + l) = 1.0;
      term(1 + l, 0) = 1.0;
      block.terms.emplace_back(num_x + static_cast<int>(i * n + l), std::move(term));
    }
    block.constant.diagonal().array() -= margin;
    problem.blocks.push_back(std::move(block));
  }
}

}  // namespace

EllipsoidCandidate invariant_ellipsoid_at(const InvariantEllipsoidProblem& m, double lambda, double margin) {
  const Eigen::MatrixXd& vertices = m.vertices;
  const Eigen::Index n = m.A.rows(), mu = m.B.cols(), q = m.C.rows();
  std::vector<std::pair<Eigen::Index, Eigen::Index>> x_entries;
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = a; b < n; ++b) x_entries.emplace_back(a, b);
  const int num_x = static_cast<int>(x_entries.size());
  const int num_y = static_cast<int>(mu * n);
  const int t_index = num_x + num_y;
  SdpProblem problem;
  problem.num_variables = t_index + 1;
  problem.objective = Eigen::VectorXd::Zero(problem.num_variables);
  problem.objective(t_index) = 1.0;

  const Eigen::Index size = 2 * n + 1;
  std::vector<std::pair<int, Eigen::MatrixXd>> shared;
  for (int k = 0; k < num_x; ++k) {
    const Eigen::MatrixXd E = symmetric_unit(n, x_entries[k].first, x_entries[k].second);
    Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
    term.topLeftCorner(n, n) = lambda * E;
    const Eigen::MatrixXd AE = m.A * E;
    term.bottomLeftCorner(n, n) = AE;
    term.topRightCorner(n, n) = AE.transpose();
    term.bottomRightCorner(n, n) = E;
    shared.emplace_back(k, std::move(term));
  }
  for (Eigen::Index i = 0; i < mu; ++i)
    for (Eigen::Index l = 0; l < n; ++l) {
      // Y(i, l): B Y has column l equal to B(:, i) Y(i, l).
      Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
      for (Eigen::Index k = 0; k < n; ++k) {
        term(n + 1 + k, l) = m.B(k, i);
        term(l, n + 1 + k) = m.B(k, i);
      }
      shared.emplace_back(num_x + static_cast<int>(i * n + l), std::move(term));
    }
  for (Eigen::Index v = 0; v < vertices.cols(); ++v) {
    LmiBlock block;
    block.constant = Eigen::MatrixXd::Zero(size, size);
    block.constant(n, n) = 1.0 - lambda;
    block.constant.block(n + 1, n, n, 1) = vertices.col(v);
    block.constant.block(n, n + 1, 1, n) = vertices.col(v).transpose();
    block.constant.diagonal().array() -= margin;
    block.terms = shared;
    problem.blocks.push_back(std::move(block));
  }
  {  // t I − C X Cᵀ ⪰ margin I
    LmiBlock block;
    block.constant = -margin * Eigen::MatrixXd::Identity(q, q);
    for (int k = 0; k < num_x; ++k)
      block.terms.emplace_back(k, -m.C * symmetric_unit(n, x_entries[k].first, x_entries[k].second) * m.C.transpose());
    block.terms.emplace_back(t_index, Eigen::MatrixXd::Identity(q, q));
    problem.blocks.push_back(std::move(block));
  }
  add_excursion_blocks(problem, m, x_entries, margin);
  {  // κ I − X ⪰ 0 keeps unobserved directions bounded
    LmiBlock block;
    block.constant = ellipsoid_bound * Eigen::MatrixXd::Identity(n, n);
    for (int k = 0; k < num_x; ++k)
      block.terms.emplace_back(k, -symmetric_unit(n, x_entries[k].first, x_entries[k].second));
    problem.blocks.push_back(std::move(block));
  }
  const SdpSolution solution = solve_sdp(problem);
  EllipsoidCandidate c;
  c.lambda = lambda;
  // Only converged points: an inaccurate one can claim a spuriously small t and win the λ search.
  if (solution.status != SdpStatus::solved) return c;
  c.X = Eigen::MatrixXd(n, n);
  for (int k = 0; k < num_x; ++k) {
    c.X(x_entries[k].first, x_entries[k].second) = solution.y(k);
    c.X(x_entries[k].second, x_entries[k].first) = solution.y(k);
  }
  c.Y = Eigen::MatrixXd(mu, n);
  for (Eigen::Index i = 0; i < mu; ++i)
    for (Eigen::Index l = 0; l < n; ++l) c.Y(i, l) = solution.y(num_x + static_cast<int>(i * n + l));
  if (Eigen::LLT<Eigen::MatrixXd>(c.X).info() != Eigen::Success) return c;
  c.has_point = true;
  c.objective = std::max(0.0, solution.y(t_index));
  return c;
}


std::vector<EllipsoidCandidate> invariant_ellipsoid_search(const InvariantEllipsoidProblem& problem, double margin,
                                                           int& sdp_solves) {
  const int grid = std::max(1, problem.lambda_grid);
  const double step = 1.0 / (grid + 1);
  std::vector<EllipsoidCandidate> candidates;
  int best = -1;
  for (int k = 1; k <= grid; ++k) {
    EllipsoidCandidate c = invariant_ellipsoid_at(problem, step * k, margin);
    ++sdp_solves;
    if (c.has_point && (best < 0 || c.objective < candidates[static_cast<size_t>(best)].objective))
      best = static_cast<int>(candidates.size());
    candidates.push_back(std::move(c));
  }
  if (best < 0) return candidates;
  const double best_lambda = candidates[static_cast<size_t>(best)].lambda;
  const double low = std::max(best_lambda - step, 1e-6), high = std::min(best_lambda + step, 1.0 - 1e-6);
  auto evaluate = [&](double lambda) {
    EllipsoidCandidate c = invariant_ellipsoid_at(problem, lambda, margin);
    ++sdp_solves;
    const double value = c.has_point ? c.objective : std::numeric_limits<double>::infinity();
    candidates.push_back(std::move(c));
    return value;
  };
  golden_section_search(low, high, problem.golden_iterations, evaluate);
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const EllipsoidCandidate& a, const EllipsoidCandidate& b) { return a.objective < b.objective; });
  return candidates;
}

}  // namespace mlsr
