// quantify_pair, compute_weighting_matrix, quantify_layers. See similarity.hpp
// and docs/similarity.md.
//
// Fixed D: the LMIs are solved in normalised coordinates z̃ = Lᵀx/ε_i
// (D = L Lᵀ), where D becomes I and ε_i becomes 1, so that one absolute SDP
// margin means the same for every problem:
//   input       [[t I, F̃ᵀ], [F̃, t I]] ⪰ μ I,                F̃ = ε_i F L⁻ᵀ, t = r
// (⇔ ‖F̃‖₂ ≤ t, the same condition as [[I, F̃ᵀ], [F̃, r² I]] ⪰ 0, but with r
// itself as objective so that the solver's tolerance applies to r, not r²)
//   contraction [[λ I, 0, M̃ᵀ], [0, α² − λ, bᵀ], [M̃, b, I]] ⪰ μ I,
//               M̃ = LᵀAL⁻ᵀ + (LᵀBw/ε_i) F̃,  b = Lᵀβ/ε_i.
// These are congruent to the paper's LMIs, so feasibility is the same; μ > 0
// (the back-off) leaves room for the solver's inaccuracy, and the point is then
// re-checked in the original coordinates by check_pair.
// Only one of ±β is needed: congruence with diag(I, −1, I) maps one block to
// the other. check_pair still checks all 2ⁿ vertices.
#include "synth/relation/similarity.hpp"
#include "synth/lmi/golden_section.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "common/core/error.hpp"
#include "synth/lmi/sdp_solver.hpp"
#include "synth/relation/similarity_box.hpp"
#include "synth/relation/similarity_interface.hpp"
#include "synth/relation/similarity_check.hpp"

namespace mlsr {

namespace {

// Back-off margins (normalised units), tried in order until a point passes.
constexpr double pair_margins[] = {1e-9, 1e-7, 1e-5, 1e-3};
// r is enlarged by this much over the exact input bound of the returned F.
constexpr double radius_relative_backoff = 1e-6;
constexpr double radius_absolute_backoff = 1e-9;
constexpr int golden_iterations = 24;
// Candidates (best first) re-checked after a λ grid before giving up.
constexpr int grid_candidates_checked = 5;

std::string format_double(double value) {
  std::ostringstream out;
  out.precision(6);
  out << value;
  return out.str();
}

Eigen::MatrixXd symmetric_unit(Eigen::Index size, Eigen::Index i, Eigen::Index j, double value) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(size, size);
  m(i, j) = value;
  m(j, i) = value;
  return m;
}

// The representatives of ±β: the vertex set with the sign of its first
// non-degenerate coordinate fixed to +.
std::vector<Eigen::VectorXd> representative_vertices(const Eigen::VectorXd& cell_widths) {
  const Eigen::MatrixXd all = deviation_vertices(cell_widths);
  std::vector<Eigen::VectorXd> kept;
  Eigen::Index first = -1;
  for (Eigen::Index d = 0; d < cell_widths.size(); ++d)
    if (cell_widths(d) > 0.0) {
      first = d;
      break;
    }
  for (Eigen::Index v = 0; v < all.cols(); ++v)
    if (first < 0 || all(first, v) > 0.0) kept.push_back(all.col(v));
  return kept;
}

// ----- fixed D -------------------------------------------------------------

// The terms of a contraction block (size 2n + 1) that carry the gain variables, the
// same in both formulations (D fixed: the gain F itself; D free: the product
// variable that replaces it): the coefficient of variable (i, l) is column i of Bw
// at rows n+1 … 2n of column l, and symmetrically.
template <typename Index>
void add_gain_terms(std::vector<std::pair<int, Eigen::MatrixXd>>& terms, const Eigen::MatrixXd& Bw,
                    Eigen::Index size, Index variable) {
  const Eigen::Index n = Bw.rows(), p = Bw.cols();
  for (Eigen::Index i = 0; i < p; ++i)
    for (Eigen::Index l = 0; l < n; ++l) {
      Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
      for (Eigen::Index k = 0; k < n; ++k) {
        term(n + 1 + k, l) = Bw(k, i);
        term(l, n + 1 + k) = Bw(k, i);
      }
      terms.emplace_back(variable(i, l), std::move(term));
    }
}

struct NormalisedPair {
  Eigen::Index n = 0, p = 0;
  Eigen::MatrixXd L;                  // D = L Lᵀ
  Eigen::MatrixXd A_normalised;       // Lᵀ A L⁻ᵀ
  Eigen::MatrixXd Bw_normalised;      // Lᵀ Bw / ε_i
  std::vector<Eigen::VectorXd> beta;  // Lᵀ β / ε_i, representatives
  double alpha2 = 1.0;
  double epsilon_from = 1.0;
};

NormalisedPair normalise(const SimilarityInput& system, const Eigen::MatrixXd& D,
                         double epsilon_from, double epsilon_to) {
  NormalisedPair pair;
  pair.n = system.A.rows();
  pair.p = system.Bw.cols();
  const Eigen::LLT<Eigen::MatrixXd> cholesky(D);
  if (cholesky.info() != Eigen::Success) throw Error("similarity: D is not positive definite");
  pair.L = cholesky.matrixL();
  const Eigen::MatrixXd Lt = pair.L.transpose();
  const Eigen::MatrixXd Lt_inverse =
      Lt.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(pair.n, pair.n));
  pair.A_normalised = Lt * system.A * Lt_inverse;
  pair.Bw_normalised = Lt * system.Bw / epsilon_from;
  for (const Eigen::VectorXd& beta : representative_vertices(system.cell_widths))
    pair.beta.push_back(Lt * beta / epsilon_from);
  const double alpha = epsilon_to / epsilon_from;
  pair.alpha2 = alpha * alpha;
  pair.epsilon_from = epsilon_from;
  return pair;
}

struct Candidate {
  bool has_point = false;
  bool certified_infeasible = false;
  double r = std::numeric_limits<double>::infinity();  // ‖F̃‖₂: the exact input bound
  double lambda = 0.0;
  Eigen::MatrixXd F_normalised;
};

// One SDP: λ fixed (lambda has a value) or a variable (joint).
Candidate solve_normalised(const NormalisedPair& pair, std::optional<double> lambda, double margin) {
  const Eigen::Index n = pair.n, p = pair.p;
  const int num_f = static_cast<int>(p * n);
  const int t_index = num_f;
  const int lambda_index = num_f + 1;
  auto f_index = [n](Eigen::Index i, Eigen::Index l) { return static_cast<int>(i * n + l); };

  SdpProblem problem;
  problem.num_variables = num_f + 1 + (lambda ? 0 : 1);
  problem.objective = Eigen::VectorXd::Zero(problem.num_variables);
  problem.objective(t_index) = 1.0;

  // Input bound, size n + p.
  {
    LmiBlock block;
    const Eigen::Index size = n + p;
    block.constant = -margin * Eigen::MatrixXd::Identity(size, size);
    for (Eigen::Index i = 0; i < p; ++i)
      for (Eigen::Index l = 0; l < n; ++l)
        block.terms.emplace_back(f_index(i, l), symmetric_unit(size, n + i, l, 1.0));
    block.terms.emplace_back(t_index, Eigen::MatrixXd::Identity(size, size));
    problem.blocks.push_back(std::move(block));
  }
  // Contraction, size 2n + 1, one per representative vertex.
  const Eigen::Index size = 2 * n + 1;
  std::vector<std::pair<int, Eigen::MatrixXd>> shared_terms;
  add_gain_terms(shared_terms, pair.Bw_normalised, size, f_index);
  if (!lambda) {
    Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
    term.topLeftCorner(n, n).setIdentity();
    term(n, n) = -1.0;
    shared_terms.emplace_back(lambda_index, std::move(term));
  }
  for (const Eigen::VectorXd& beta : pair.beta) {
    LmiBlock block;
    block.constant = Eigen::MatrixXd::Zero(size, size);
    const double fixed_lambda = lambda.value_or(0.0);
    block.constant.topLeftCorner(n, n) = fixed_lambda * Eigen::MatrixXd::Identity(n, n);
    block.constant(n, n) = pair.alpha2 - fixed_lambda;
    block.constant.bottomLeftCorner(n, n) = pair.A_normalised;
    block.constant.topRightCorner(n, n) = pair.A_normalised.transpose();
    block.constant.block(n + 1, n, n, 1) = beta;
    block.constant.block(n, n + 1, 1, n) = beta.transpose();
    block.constant.bottomRightCorner(n, n).setIdentity();
    block.constant.diagonal().array() -= margin;
    block.terms = shared_terms;
    problem.blocks.push_back(std::move(block));
  }

  const SdpSolution solution = solve_sdp(problem);
  Candidate candidate;
  if (solution.status == SdpStatus::infeasible) {
    candidate.certified_infeasible = true;
    return candidate;
  }
  if (solution.status == SdpStatus::failed || solution.status == SdpStatus::unbounded) return candidate;
  candidate.has_point = true;
  candidate.F_normalised = Eigen::MatrixXd(p, n);
  for (Eigen::Index i = 0; i < p; ++i)
    for (Eigen::Index l = 0; l < n; ++l) candidate.F_normalised(i, l) = solution.y(f_index(i, l));
  candidate.lambda = lambda ? *lambda : solution.y(lambda_index);
  candidate.r = candidate.F_normalised.size() == 0
                    ? 0.0
                    : Eigen::JacobiSVD<Eigen::MatrixXd>(candidate.F_normalised).singularValues()(0);
  return candidate;
}

// Back to the grid frame, back off r and re-check. Sets `result` when it passes.
bool certify(const SimilarityInput& system, const Eigen::MatrixXd& D, const NormalisedPair& pair,
             double epsilon_to, const Candidate& candidate, PairSimilarity& result,
             std::string& last_failure) {
  if (!candidate.has_point) return false;
  const Eigen::MatrixXd F = candidate.F_normalised * pair.L.transpose() / pair.epsilon_from;
  // The exact smallest r for this F: ε_i ‖F L⁻ᵀ‖₂ (recomputed from F, not the solver's t).
  const Eigen::MatrixXd FL = pair.L.triangularView<Eigen::Lower>().solve(F.transpose()).transpose();
  const double r_exact =
      F.size() == 0 ? 0.0
                    : pair.epsilon_from * Eigen::JacobiSVD<Eigen::MatrixXd>(FL).singularValues()(0);
  const double r = r_exact * (1.0 + radius_relative_backoff) + radius_absolute_backoff;
  const PairCheck check = check_pair(system, D, pair.epsilon_from, epsilon_to, F, candidate.lambda, r);
  if (!check.passed) {
    last_failure = check.reason;
    return false;
  }
  result.feasible = true;
  result.F = F;
  result.r = r;
  result.lambda = candidate.lambda;
  result.delta = delta_from_r(r);
  result.failure.clear();
  return true;
}

// λ on the grid α² k/(N+1), k = 1..N, then golden section around the best
// (r(λ) is convex for fixed D). Returns candidates, best first.
std::vector<Candidate> grid_search(const NormalisedPair& pair, int lambda_grid, double margin,
                                   int& solves) {
  std::vector<Candidate> candidates;
  const double step = pair.alpha2 / (lambda_grid + 1);
  int best = -1;
  for (int k = 1; k <= lambda_grid; ++k) {
    candidates.push_back(solve_normalised(pair, step * k, margin));
    ++solves;
    if (candidates.back().has_point &&
        (best < 0 || candidates.back().r < candidates[static_cast<std::size_t>(best)].r))
      best = k - 1;
  }
  if (best >= 0) {
    double low = step * best;         // λ_{k−1} (0 when k = 1)
    double high = step * (best + 2);  // λ_{k+1} (α² when k = N)
    auto evaluate = [&](double lambda) {
      Candidate c = solve_normalised(pair, lambda, margin);
      ++solves;
      candidates.push_back(c);
      return c.has_point ? c.r : std::numeric_limits<double>::infinity();
    };
    golden_section_search(low, high, golden_iterations, evaluate);
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) {
                     if (a.has_point != b.has_point) return a.has_point;
                     return a.r < b.r;
                   });
  return candidates;
}

// ----- free D (layer 1's self-pair) ----------------------------------------

// D only steers the search (every δ is then certified with D fixed), so its
// SDPs need less accuracy.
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

// Self-pair (α = 1) in x̂ = x/ε, where the relation is x̂ᵀDx̂ ≤ 1 (D itself is
// unchanged), with P = D⁻¹ and L̂ = F̂ P free (F̂ = ε F):
//   [[P, L̂ᵀ], [L̂, t I]] ⪰ 0,
//   [[λP, 0, (AP + BwL̂)ᵀ], [0, 1 − λ, β̂ᵀ], [AP + BwL̂, β̂, P]] ⪰ 0,  β̂ = β/ε,
//   I − C P Cᵀ ⪰ 0   (C'C ⪯ D), and, only when C'C is singular (P could grow
//   without bound in unobserved directions), κ I − P ⪰ 0.
FreeDSolution solve_free_d(const SimilarityInput& system, double epsilon, double lambda,
                           const std::vector<Eigen::VectorXd>& beta, double kappa) {
  const Eigen::Index n = system.A.rows(), p = system.Bw.cols(), q = system.C.rows();
  std::vector<std::pair<Eigen::Index, Eigen::Index>> p_entries;
  for (Eigen::Index b = 0; b < n; ++b)
    for (Eigen::Index a = 0; a <= b; ++a) p_entries.emplace_back(a, b);
  const int num_p = static_cast<int>(p_entries.size());
  const int num_l = static_cast<int>(p * n);
  const int t_index = num_p + num_l;
  auto l_index = [&](Eigen::Index i, Eigen::Index l) { return num_p + static_cast<int>(i * n + l); };
  constexpr double margin = 1e-8;

  SdpProblem problem;
  problem.num_variables = t_index + 1;
  problem.objective = Eigen::VectorXd::Zero(problem.num_variables);
  problem.objective(t_index) = 1.0;

  {  // input bound
    const Eigen::Index size = n + p;
    LmiBlock block;
    block.constant = Eigen::MatrixXd::Zero(size, size);
    for (int k = 0; k < num_p; ++k)
      block.terms.emplace_back(k, symmetric_unit(size, p_entries[k].first, p_entries[k].second, 1.0));
    for (Eigen::Index i = 0; i < p; ++i)
      for (Eigen::Index l = 0; l < n; ++l)
        block.terms.emplace_back(l_index(i, l), symmetric_unit(size, n + i, l, 1.0));
    Eigen::MatrixXd t_term = Eigen::MatrixXd::Zero(size, size);
    t_term.bottomRightCorner(p, p).setIdentity();
    block.terms.emplace_back(t_index, t_term);
    problem.blocks.push_back(std::move(block));
  }
  const Eigen::Index size = 2 * n + 1;
  std::vector<std::pair<int, Eigen::MatrixXd>> shared_terms;
  for (int k = 0; k < num_p; ++k) {
    const Eigen::MatrixXd E = symmetric_unit(n, p_entries[k].first, p_entries[k].second, 1.0);
    Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
    term.topLeftCorner(n, n) = lambda * E;
    const Eigen::MatrixXd AE = system.A * E;
    term.bottomLeftCorner(n, n) = AE;
    term.topRightCorner(n, n) = AE.transpose();
    term.bottomRightCorner(n, n) = E;
    shared_terms.emplace_back(k, std::move(term));
  }
  add_gain_terms(shared_terms, system.Bw, size, l_index);
  for (const Eigen::VectorXd& beta_x : beta) {
    const Eigen::VectorXd scaled = beta_x / epsilon;
    LmiBlock block;
    block.constant = Eigen::MatrixXd::Zero(size, size);
    block.constant(n, n) = 1.0 - lambda;
    block.constant.block(n + 1, n, n, 1) = scaled;
    block.constant.block(n, n + 1, 1, n) = scaled.transpose();
    block.constant.diagonal().array() -= margin;
    block.terms = shared_terms;
    problem.blocks.push_back(std::move(block));
  }
  if (q > 0) {  // I − C P Cᵀ ⪰ 0
    LmiBlock block;
    block.constant = Eigen::MatrixXd::Identity(q, q);
    for (int k = 0; k < num_p; ++k) {
      const Eigen::MatrixXd E = symmetric_unit(n, p_entries[k].first, p_entries[k].second, 1.0);
      block.terms.emplace_back(k, -system.C * E * system.C.transpose());
    }
    problem.blocks.push_back(std::move(block));
  }
  if (kappa > 0.0) {  // κ I − P ⪰ 0
    LmiBlock block;
    block.constant = kappa * Eigen::MatrixXd::Identity(n, n);
    for (int k = 0; k < num_p; ++k)
      block.terms.emplace_back(k, -symmetric_unit(n, p_entries[k].first, p_entries[k].second, 1.0));
    problem.blocks.push_back(std::move(block));
  }

  const SdpSolution solution = solve_sdp(problem, free_d_options());
  FreeDSolution result;
  // Only converged points: an inaccurate one can claim a spuriously small t
  // and would win the λ search.
  if (solution.status != SdpStatus::solved) return result;
  result.P_normalised = Eigen::MatrixXd(n, n);
  for (int k = 0; k < num_p; ++k) {
    result.P_normalised(p_entries[k].first, p_entries[k].second) = solution.y(k);
    result.P_normalised(p_entries[k].second, p_entries[k].first) = solution.y(k);
  }
  if (Eigen::LLT<Eigen::MatrixXd>(result.P_normalised).info() != Eigen::Success) return result;
  result.has_point = true;
  result.objective = std::max(0.0, solution.y(t_index));
  return result;
}

void check_matrix(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.rows() != rows || m.cols() != cols)
    throw Error(std::string("similarity: ") + name + " is " + std::to_string(m.rows()) + "x" +
                std::to_string(m.cols()) + ", expected " + std::to_string(rows) + "x" +
                std::to_string(cols));
  if (!m.allFinite()) throw Error(std::string("similarity: ") + name + " has non-finite entries");
}

void validate_system(const SimilarityInput& system) {
  const Eigen::Index n = system.A.rows();
  if (n < 1) throw Error("similarity: A is empty");
  check_matrix(system.A, n, n, "A");
  if (system.Bw.cols() < 1) throw Error("similarity: Bw has no columns (no noise)");
  check_matrix(system.Bw, n, system.Bw.cols(), "Bw");
  check_matrix(system.C, system.C.rows(), n, "C");
  if (system.cell_widths.size() != n)
    throw Error("similarity: " + std::to_string(system.cell_widths.size()) +
                " cell widths for a state of dimension " + std::to_string(n));
  for (Eigen::Index d = 0; d < n; ++d)
    if (!std::isfinite(system.cell_widths(d)) || system.cell_widths(d) < 0.0)
      throw Error("similarity: cell width " + std::to_string(d + 1) + " is " +
                  format_double(system.cell_widths(d)) + ", expected a finite value >= 0");
  if (system.lambda_grid < 1)
    throw Error("similarity: lambda_grid is " + std::to_string(system.lambda_grid) +
                ", expected >= 1");
}

void validate_weighting_matrix(const SimilarityInput& system, const Eigen::MatrixXd& D) {
  const Eigen::Index n = system.A.rows();
  check_matrix(D, n, n, "D");
  if ((D - D.transpose()).norm() > 1e-10 * D.norm())
    throw Error("similarity: D is not symmetric");
  if (Eigen::LLT<Eigen::MatrixXd>(D).info() != Eigen::Success)
    throw Error("similarity: D is not positive definite");
  const double ratio = output_condition_ratio(system.C, D);
  if (!satisfies_output_condition(ratio))
    throw Error("similarity: D violates C'C <= D (condition 1 of the relation): the largest "
                "eigenvalue of (C'C, D) is " + format_double(ratio) +
                ", expected <= 1; scale D up by at least that factor");
}

// D = P⁻¹, symmetrised, scaled up if the solver's point misses C'C ⪯ D by
// rounding. Empty when P is not positive definite.
Eigen::MatrixXd weighting_matrix_from(const Eigen::MatrixXd& P, const Eigen::MatrixXd& C) {
  const Eigen::LLT<Eigen::MatrixXd> cholesky(P);
  if (cholesky.info() != Eigen::Success) return {};
  Eigen::MatrixXd D = cholesky.solve(Eigen::MatrixXd::Identity(P.rows(), P.cols()));
  D = 0.5 * (D + D.transpose()).eval();
  if (Eigen::LLT<Eigen::MatrixXd>(D).info() != Eigen::Success) return {};
  for (int attempt = 0; attempt < 8; ++attempt) {
    const double ratio = output_condition_ratio(C, D);
    if (ratio <= 1.0) return D;
    D *= ratio * (1.0 + 1e-12);
  }
  return {};
}

}  // namespace

double delta_from_r(double r) {
  if (!(r >= 0.0)) return 1.0;
  // Identical Gaussians: the distance is exactly 0 (erf(0) = 0 exactly), not 4 ulps of
  // the smallest subnormal, which printed as δ = 2e-323 for every δ = 0 relation.
  if (r == 0.0) return 0.0;
  const double exact = std::erf(r / (2.0 * std::numbers::sqrt2));
  // A few ulps up: erf is accurate to about one ulp.
  double up = exact;
  for (int k = 0; k < 4; ++k) up = std::nextafter(up, 2.0);
  return std::min(1.0, up);
}

void validate_similarity_input(const SimilarityInput& input) {
  validate_system(input);
  if (input.epsilon.empty()) throw Error("similarity: no layers (epsilon is empty)");
  for (std::size_t i = 0; i < input.epsilon.size(); ++i) {
    if (!std::isfinite(input.epsilon[i]) || input.epsilon[i] <= 0.0)
      throw Error("similarity: epsilon of layer " + std::to_string(i + 1) + " is " +
                  format_double(input.epsilon[i]) + ", expected a finite value > 0");
    if (i > 0 && !(input.epsilon[i] < input.epsilon[i - 1]))
      throw Error("similarity: epsilon must be strictly decreasing over layers, but layer " +
                  std::to_string(i + 1) + " has " + format_double(input.epsilon[i]) +
                  " after " + format_double(input.epsilon[i - 1]));
  }
  if (input.D) validate_weighting_matrix(input, *input.D);
}

PairSimilarity quantify_pair(const SimilarityInput& system, const Eigen::MatrixXd& D,
                             double epsilon_from, double epsilon_to, LambdaSearch search) {
  validate_system(system);
  validate_weighting_matrix(system, D);
  if (!(epsilon_from > 0.0) || !(epsilon_to > 0.0) || !std::isfinite(epsilon_from) ||
      !std::isfinite(epsilon_to))
    throw Error("similarity: epsilon must be finite and > 0, got " + format_double(epsilon_from) +
                " and " + format_double(epsilon_to));
  const NormalisedPair pair = normalise(system, D, epsilon_from, epsilon_to);
  PairSimilarity result;
  result.F = Eigen::MatrixXd::Zero(system.Bw.cols(), system.A.rows());
  std::string last_failure = "the SDP returned no point";

  if (search != LambdaSearch::grid) {
    for (const double margin : pair_margins) {
      const Candidate candidate = solve_normalised(pair, std::nullopt, margin);
      ++result.sdp_solves;
      if (candidate.certified_infeasible) {
        // Not final in `automatic`: the grid double-checks the claim (a wrong
        // claim would cost optimality only, never soundness).
        last_failure = "the LMIs are infeasible (solver certificate)";
        break;
      }
      if (certify(system, D, pair, epsilon_to, candidate, result, last_failure)) return result;
    }
    if (search == LambdaSearch::joint) {
      result.failure = last_failure;
      return result;
    }
  }
  // The grid once at the smallest margin; if its best points fail the
  // re-check, re-solve only at their λ with larger margins.
  const std::vector<Candidate> candidates =
      grid_search(pair, system.lambda_grid, pair_margins[0], result.sdp_solves);
  if (candidates.empty() || !candidates.front().has_point) {
    result.failure = "the LMIs are infeasible for every lambda on the grid";
    return result;
  }
  for (const double margin : pair_margins) {
    for (std::size_t c = 0; c < candidates.size() && c < static_cast<std::size_t>(grid_candidates_checked); ++c) {
      if (!candidates[c].has_point) break;
      if (margin == pair_margins[0]) {
        if (certify(system, D, pair, epsilon_to, candidates[c], result, last_failure)) return result;
        continue;
      }
      const Candidate backed_off = solve_normalised(pair, candidates[c].lambda, margin);
      ++result.sdp_solves;
      if (certify(system, D, pair, epsilon_to, backed_off, result, last_failure)) return result;
    }
  }
  result.failure = last_failure;
  return result;
}

Eigen::MatrixXd compute_weighting_matrix(const SimilarityInput& system, double epsilon) {
  validate_system(system);
  if (!(epsilon > 0.0) || !std::isfinite(epsilon))
    throw Error("similarity: epsilon must be finite and > 0, got " + format_double(epsilon));
  const std::vector<Eigen::VectorXd> beta = representative_vertices(system.cell_widths);
  // With C'C ≻ 0, C'C ⪯ D bounds P = D⁻¹ already. Otherwise bound the
  // semi-axes of the relation ellipsoid, ε √eig(P), by 100 × max(ε, largest
  // cell width): generous, and small enough to keep CSDP well scaled.
  const double largest_width = system.cell_widths.size() ? system.cell_widths.maxCoeff() : 0.0;
  const Eigen::Index n = system.A.rows();
  const bool observed =
      system.C.rows() > 0 &&
      Eigen::FullPivLU<Eigen::MatrixXd>(system.C.transpose() * system.C).rank() == n;
  const double kappa = observed ? 0.0 : std::pow(1e2 * std::max(1.0, largest_width / epsilon), 2);

  const int grid = system.lambda_grid;
  const double step = 1.0 / (grid + 1);
  std::vector<FreeDSolution> candidates;
  int best_index = -1;
  double best_objective = std::numeric_limits<double>::infinity();
  for (int k = 1; k <= grid; ++k) {
    FreeDSolution s = solve_free_d(system, epsilon, step * k, beta, kappa);
    if (!s.has_point) continue;
    if (s.objective < best_objective) {
      best_objective = s.objective;
      best_index = k;
    }
    candidates.push_back(std::move(s));
  }
  if (best_index < 0)
    throw Error("similarity: no weighting matrix D makes layer 1 (epsilon = " +
                format_double(epsilon) +
                ") invariant: the self-pair LMIs are infeasible for every lambda; use a larger "
                "epsilon, finer cells or give D");
  {  // golden section between the grid neighbours (a local refinement: λ P is bilinear)
    double low = step * (best_index - 1), high = step * (best_index + 1);
    auto evaluate = [&](double lambda) {
      FreeDSolution s = solve_free_d(system, epsilon, lambda, beta, kappa);
      const double value = s.has_point ? s.objective : std::numeric_limits<double>::infinity();
      if (s.has_point) candidates.push_back(std::move(s));
      return value;
    };
    golden_section_search(low, high, golden_iterations / 2, evaluate);
  }
  // The solver's t is a claim; certify the best few D's with the fixed-D pair
  // (the path every reported δ takes) and keep the one with the smallest r.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const FreeDSolution& a, const FreeDSolution& b) { return a.objective < b.objective; });
  Eigen::MatrixXd best_D;
  double best_r = std::numeric_limits<double>::infinity();
  for (std::size_t c = 0; c < candidates.size() && c < static_cast<std::size_t>(grid_candidates_checked); ++c) {
    Eigen::MatrixXd D = weighting_matrix_from(candidates[c].P_normalised, system.C);
    if (D.size() == 0) continue;
    const PairSimilarity self = quantify_pair(system, D, epsilon, epsilon, LambdaSearch::joint);
    if (self.feasible && self.r < best_r) {
      best_r = self.r;
      best_D = std::move(D);
    }
  }
  if (best_D.size() == 0)
    throw Error("similarity: no weighting matrix D found for layer 1 (epsilon = " +
                format_double(epsilon) + "): no candidate D passed the re-check of the self-pair; "
                "use a larger epsilon, finer cells or give D");
  return best_D;
}


ErrorSet layer_error_set(const LayerSimilarity& layers) {
  return layers.shape == RelationShape::box ? ErrorSet::box_set(layers.box) : ErrorSet::ellipsoid(layers.D);
}

LayerSimilarity quantify_layers(const SimilarityInput& input) {
  if (input.feedback != FeedbackMode::none) return quantify_with_interface(input);
  if (input.shape == RelationShape::box) return quantify_box_layers(input);
  validate_similarity_input(input);
  const Eigen::MatrixXd D = input.D ? *input.D : compute_weighting_matrix(input, input.epsilon.front());
  return assemble_layers(input, D, [&](double from, double to) { return quantify_pair(input, D, from, to); });
}

LayerSimilarity assemble_layers(const SimilarityInput& input, const Eigen::MatrixXd& D,
                                const std::function<PairSimilarity(double, double)>& pair_of) {
  const std::size_t layers = input.epsilon.size();
  const Eigen::Index L = static_cast<Eigen::Index>(layers);
  LayerSimilarity result;
  result.D = D;
  result.delta = Eigen::MatrixXd::Ones(L, L);
  result.r = Eigen::MatrixXd::Constant(L, L, std::numeric_limits<double>::infinity());
  result.lambda = Eigen::MatrixXd::Zero(L, L);
  result.F.assign(layers, std::vector<Eigen::MatrixXd>(layers));
  for (std::size_t i = 0; i < layers; ++i)
    for (std::size_t j = 0; j < layers; ++j) {
      const PairSimilarity pair = pair_of(input.epsilon[i], input.epsilon[j]);
      const auto ii = static_cast<Eigen::Index>(i), jj = static_cast<Eigen::Index>(j);
      result.F[i][j] = pair.F;
      if (pair.feasible) {
        result.delta(ii, jj) = pair.delta;
        result.r(ii, jj) = pair.r;
        result.lambda(ii, jj) = pair.lambda;
      } else {
        result.warnings.push_back("pair (" + std::to_string(i + 1) + ", " + std::to_string(j + 1) +
                                  ") with epsilon " + format_double(input.epsilon[i]) + " -> " +
                                  format_double(input.epsilon[j]) +
                                  " is infeasible (" + pair.failure +
                                  "); delta = 1: this switch is never useful");
      }
    }
  return result;
}

}  // namespace mlsr
