// compute_weighting_matrix: the grid relations' D from layer 1's self-pair (similarity.hpp).
//
// Self-pair (α = 1) in x̂ = x/ε, where the relation is x̂ᵀDx̂ ≤ 1 (D itself is unchanged), with
// P = D⁻¹ and L̂ = F̂ P free (F̂ = ε F): the invariant ellipsoid's λ-LMI (synth/lmi/
// ellipsoid_lmi.hpp) with X = P and the gain input G = Bw, plus the input bound:
//   [[P, L̂ᵀ], [L̂, t I]] ⪰ 0,
//   [[λP, 0, (AP + BwL̂)ᵀ], [0, 1 − λ, β̂ᵀ], [AP + BwL̂, β̂, P]] ⪰ μ I,  β̂ = β/ε,
//   I − C P Cᵀ ⪰ 0   (C'C ⪯ D), and, only when C'C is singular (P could grow
//   without bound in unobserved directions), κ I − P ⪰ 0.
// D only steers the search (every δ is then certified with D fixed), so its SDPs need less
// accuracy; the best few D's are certified by quantify_pair on the self-pair.
#include <cmath>
#include <limits>

#include "common/core/error.hpp"
#include "synth/lmi/ellipsoid_lmi.hpp"
#include "synth/lmi/lambda_search.hpp"
#include "synth/lmi/sdp_solver.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_check.hpp"
#include "synth/relation/similarity_validation.hpp"

namespace mlsr {
namespace {

constexpr int golden_iterations = 12;
constexpr double free_d_margin = 1e-8;
// Candidates (best first) re-checked by the self-pair before giving up.
constexpr std::size_t candidates_checked = 5;

SdpOptions free_d_options() {
  SdpOptions options;
  options.tolerance = 1e-7;
  return options;
}

struct FreeDSolution {
  bool has_point = false;
  double objective = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd P_normalised;  // P = D⁻¹
};

// [[P, L̂ᵀ], [L̂, t I]] ⪰ 0, size n + p.
LmiBlock input_bound_block(const SymmetricVariable& x, Eigen::Index n, Eigen::Index p, int t_index) {
  const Eigen::Index size = n + p;
  LmiBlock block;
  block.constant = Eigen::MatrixXd::Zero(size, size);
  for (int k = 0; k < x.count(); ++k)
    block.terms.emplace_back(k, symmetric_unit(size, x.entries[k].first, x.entries[k].second));
  for (Eigen::Index i = 0; i < p; ++i)
    for (Eigen::Index l = 0; l < n; ++l)
      block.terms.emplace_back(x.count() + static_cast<int>(i * n + l), symmetric_unit(size, n + i, l));
  Eigen::MatrixXd t_term = Eigen::MatrixXd::Zero(size, size);
  t_term.bottomRightCorner(p, p).setIdentity();
  block.terms.emplace_back(t_index, t_term);
  return block;
}

FreeDSolution solve_free_d(const SimilarityInput& system, double epsilon, double lambda,
                           const std::vector<Eigen::VectorXd>& beta, double kappa) {
  const Eigen::Index n = system.A.rows(), p = system.Bw.cols(), q = system.C.rows();
  const SymmetricVariable x = symmetric_variable(n, EntryOrder::column_major);
  const int t_index = x.count() + static_cast<int>(p * n);

  SdpProblem problem;
  problem.num_variables = t_index + 1;
  problem.objective = Eigen::VectorXd::Zero(problem.num_variables);
  problem.objective(t_index) = 1.0;
  problem.blocks.push_back(input_bound_block(x, n, p, t_index));
  LmiTerms shared_terms;
  add_shape_terms(shared_terms, x, system.A, lambda);
  add_gain_terms(shared_terms, system.Bw, 2 * n + 1, x.count());
  const Eigen::MatrixXd base = variable_shape_base(n, 1.0 - lambda);
  for (const Eigen::VectorXd& beta_x : beta)
    problem.blocks.push_back(vertex_block(base, beta_x / epsilon, free_d_margin, shared_terms));
  if (q > 0) problem.blocks.push_back(output_block(x, system.C, 1.0, -1));  // I − C P Cᵀ ⪰ 0
  if (kappa > 0.0) problem.blocks.push_back(bound_block(x, n, kappa));     // κ I − P ⪰ 0

  const SdpSolution solution = solve_sdp(problem, free_d_options());
  FreeDSolution result;
  // Only converged points: an inaccurate one can claim a spuriously small t and would win the λ search.
  if (solution.status != SdpStatus::solved) return result;
  result.P_normalised = shape_from(x, n, solution.y);
  if (Eigen::LLT<Eigen::MatrixXd>(result.P_normalised).info() != Eigen::Success) return result;
  result.has_point = true;
  result.objective = std::max(0.0, solution.y(t_index));
  return result;
}

// D = P⁻¹, symmetrised, scaled up if the solver's point misses C'C ⪯ D by rounding
// (repair_output_condition, repeated until it holds). Empty when P is not positive definite.
Eigen::MatrixXd weighting_matrix_from(const Eigen::MatrixXd& P, const Eigen::MatrixXd& C) {
  const Eigen::LLT<Eigen::MatrixXd> cholesky(P);
  if (cholesky.info() != Eigen::Success) return {};
  Eigen::MatrixXd D = cholesky.solve(Eigen::MatrixXd::Identity(P.rows(), P.cols()));
  D = 0.5 * (D + D.transpose()).eval();
  if (Eigen::LLT<Eigen::MatrixXd>(D).info() != Eigen::Success) return {};
  for (int attempt = 0; attempt < 8; ++attempt)
    if (repair_output_condition(D, C) == 1.0) return D;
  return {};
}

}  // namespace

Eigen::MatrixXd compute_weighting_matrix(const SimilarityInput& system, double epsilon) {
  validate_similarity_system(system);
  validate_epsilon(epsilon);
  const std::vector<Eigen::VectorXd> beta = representative_vertices(system.cell_widths);
  // With C'C ≻ 0, C'C ⪯ D bounds P = D⁻¹ already. Otherwise bound the semi-axes of the relation
  // ellipsoid, ε √eig(P), by 100 × max(ε, largest cell width): generous, and small enough to keep
  // CSDP well scaled.
  const double largest_width = system.cell_widths.size() ? system.cell_widths.maxCoeff() : 0.0;
  const Eigen::Index n = system.A.rows();
  const bool observed =
      system.C.rows() > 0 && Eigen::FullPivLU<Eigen::MatrixXd>(system.C.transpose() * system.C).rank() == n;
  const double kappa = observed ? 0.0 : std::pow(1e2 * std::max(1.0, largest_width / epsilon), 2);

  // The λ grid and a golden section between the best point's neighbours (a local refinement:
  // λ P is bilinear).
  const LambdaGrid grid{1.0, system.lambda_grid, golden_iterations, LambdaBracket::grid_neighbours};
  std::vector<FreeDSolution> candidates = lambda_search<FreeDSolution>(
      grid, [&](double lambda) { return solve_free_d(system, epsilon, lambda, beta, kappa); },
      [](const FreeDSolution& s) { return s.objective; });
  if (candidates.empty() || !candidates.front().has_point)
    throw Error("similarity: no weighting matrix D makes layer 1 (epsilon = " + similarity_text(epsilon) +
                ") invariant: the self-pair LMIs are infeasible for every lambda; use a larger "
                "epsilon, finer cells or give D");
  // The solver's t is a claim; certify the best few D's with the fixed-D pair (the path every
  // reported δ takes) and keep the one with the smallest r.
  Eigen::MatrixXd best_D;
  double best_r = std::numeric_limits<double>::infinity();
  for (std::size_t c = 0; c < candidates.size() && c < candidates_checked && candidates[c].has_point; ++c) {
    Eigen::MatrixXd D = weighting_matrix_from(candidates[c].P_normalised, system.C);
    if (D.size() == 0) continue;
    const PairSimilarity self = quantify_pair(system, D, epsilon, epsilon, LambdaSearch::joint);
    if (self.feasible && self.r < best_r) {
      best_r = self.r;
      best_D = std::move(D);
    }
  }
  if (best_D.size() == 0)
    throw Error("similarity: no weighting matrix D found for layer 1 (epsilon = " + similarity_text(epsilon) +
                "): no candidate D passed the re-check of the self-pair; "
                "use a larger epsilon, finer cells or give D");
  return best_D;
}

}  // namespace mlsr
