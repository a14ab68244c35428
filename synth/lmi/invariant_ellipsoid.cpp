// invariant_ellipsoid_at and invariant_ellipsoid_search. See invariant_ellipsoid.hpp.
#include "synth/lmi/invariant_ellipsoid.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "synth/lmi/ellipsoid_lmi.hpp"
#include "synth/lmi/lambda_search.hpp"
#include "synth/lmi/sdp_solver.hpp"

namespace mlsr {
namespace {

constexpr double ellipsoid_bound = 1e3;  // X ⪯ κ I in normalised units

// The input excursion's blocks: max over the set of |K_i e| ≤ k_i is [[k_i², Y_i], [Y_iᵀ, X]] ⪰ 0
// (Y_i the i-th row of Y = K X), one block per input with a finite k_i.
void add_excursion_blocks(SdpProblem& problem, const InvariantEllipsoidProblem& m, const SymmetricVariable& x,
                          double margin) {
  const Eigen::Index n = m.A.rows(), mu = m.B.cols();
  const int num_x = x.count();
  for (Eigen::Index i = 0; i < mu; ++i) {
    if (!std::isfinite(m.excursion(i))) continue;
    LmiBlock block;
    const Eigen::Index bs = n + 1;
    block.constant = Eigen::MatrixXd::Zero(bs, bs);
    block.constant(0, 0) = m.excursion(i) * m.excursion(i);
    for (int k = 0; k < num_x; ++k) {
      Eigen::MatrixXd term = Eigen::MatrixXd::Zero(bs, bs);
      term.bottomRightCorner(n, n) = symmetric_unit(n, x.entries[k].first, x.entries[k].second);
      block.terms.emplace_back(k, std::move(term));
    }
    for (Eigen::Index l = 0; l < n; ++l)
      block.terms.emplace_back(num_x + static_cast<int>(i * n + l), symmetric_unit(bs, 0, 1 + l));
    block.constant.diagonal().array() -= margin;
    problem.blocks.push_back(std::move(block));
  }
}

}  // namespace

EllipsoidCandidate invariant_ellipsoid_at(const InvariantEllipsoidProblem& m, double lambda, double margin) {
  const Eigen::Index n = m.A.rows(), mu = m.B.cols();
  const SymmetricVariable x = symmetric_variable(n, EntryOrder::row_major);
  const int num_x = x.count();
  const int t_index = num_x + static_cast<int>(mu * n);
  SdpProblem problem;
  problem.num_variables = t_index + 1;
  problem.objective = Eigen::VectorXd::Zero(problem.num_variables);
  problem.objective(t_index) = 1.0;

  LmiTerms shared;
  add_shape_terms(shared, x, m.A, lambda);
  add_gain_terms(shared, m.B, 2 * n + 1, num_x);
  const Eigen::MatrixXd base = variable_shape_base(n, 1.0 - lambda);
  for (Eigen::Index v = 0; v < m.vertices.cols(); ++v)
    problem.blocks.push_back(vertex_block(base, m.vertices.col(v), margin, shared));
  problem.blocks.push_back(output_block(x, m.C, -margin, t_index));  // t I − C X Cᵀ ⪰ margin I
  add_excursion_blocks(problem, m, x, margin);
  problem.blocks.push_back(bound_block(x, n, ellipsoid_bound));  // keeps unobserved directions bounded
  const SdpSolution solution = solve_sdp(problem);
  EllipsoidCandidate c;
  c.lambda = lambda;
  // Only converged points: an inaccurate one can claim a spuriously small t and win the λ search.
  if (solution.status != SdpStatus::solved) return c;
  c.X = shape_from(x, n, solution.y);
  c.Y = gain_from(mu, n, num_x, solution.y);
  if (Eigen::LLT<Eigen::MatrixXd>(c.X).info() != Eigen::Success) return c;
  c.has_point = true;
  c.objective = std::max(0.0, solution.y(t_index));
  return c;
}

std::vector<EllipsoidCandidate> invariant_ellipsoid_search(const InvariantEllipsoidProblem& problem, double margin,
                                                           int& sdp_solves) {
  const LambdaGrid grid{1.0, std::max(1, problem.lambda_grid), problem.golden_iterations, LambdaBracket::clamped};
  return lambda_search<EllipsoidCandidate>(
      grid,
      [&](double lambda) {
        ++sdp_solves;
        return invariant_ellipsoid_at(problem, lambda, margin);
      },
      [](const EllipsoidCandidate& c) { return c.objective; });
}

}  // namespace mlsr
