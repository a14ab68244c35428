// quantify_pair: one grid pair with D fixed (similarity.hpp, docs/similarity.md).
//
// The LMIs are solved in normalised coordinates z̃ = Lᵀx/ε_i (D = L Lᵀ), where D becomes I and
// ε_i becomes 1, so that one absolute SDP margin means the same for every problem:
//   input       [[t I, F̃ᵀ], [F̃, t I]] ⪰ μ I,                F̃ = ε_i F L⁻ᵀ, t = r
// (⇔ ‖F̃‖₂ ≤ t, the same condition as [[I, F̃ᵀ], [F̃, r² I]] ⪰ 0, but with r itself as
// objective so that the solver's tolerance applies to r, not r²)
//   contraction [[λ I, 0, M̃ᵀ], [0, α² − λ, bᵀ], [M̃, b, I]] ⪰ μ I,
//               M̃ = LᵀAL⁻ᵀ + (LᵀBw/ε_i) F̃,  b = Lᵀβ/ε_i
// (the λ-LMI of synth/lmi/ellipsoid_lmi.hpp with X fixed to I and the gain F̃ itself as Y).
// These are congruent to the paper's LMIs, so feasibility is the same; μ > 0 (the back-off,
// margin_ladder.hpp) leaves room for the solver's inaccuracy, and the point is then re-checked
// in the original coordinates by check_pair. Only one of ±β is needed: congruence with
// diag(I, −1, I) maps one block to the other. check_pair still checks all 2ⁿ vertices.
#include <cmath>
#include <limits>
#include <optional>

#include "common/core/error.hpp"
#include "synth/lmi/ellipsoid_lmi.hpp"
#include "synth/lmi/lambda_search.hpp"
#include "synth/lmi/margin_ladder.hpp"
#include "synth/lmi/sdp_solver.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_check.hpp"
#include "synth/relation/similarity_validation.hpp"

namespace mlsr {
namespace {

constexpr int golden_iterations = 24;
// Candidates (best first) re-checked after a λ grid before giving up.
constexpr std::size_t grid_candidates_checked = 5;

struct NormalisedPair {
  Eigen::Index n = 0, p = 0;
  Eigen::MatrixXd L;                  // D = L Lᵀ
  Eigen::MatrixXd A_normalised;       // Lᵀ A L⁻ᵀ
  Eigen::MatrixXd Bw_normalised;      // Lᵀ Bw / ε_i
  std::vector<Eigen::VectorXd> beta;  // Lᵀ β / ε_i, representatives
  double alpha2 = 1.0;
  double epsilon_from = 1.0;
};

NormalisedPair normalise(const SimilarityInput& system, const Eigen::MatrixXd& D, double epsilon_from,
                         double epsilon_to) {
  NormalisedPair pair;
  pair.n = system.A.rows();
  pair.p = system.Bw.cols();
  const Eigen::LLT<Eigen::MatrixXd> cholesky(D);
  if (cholesky.info() != Eigen::Success) throw Error("similarity: D is not positive definite");
  pair.L = cholesky.matrixL();
  const Eigen::MatrixXd Lt = pair.L.transpose();
  const Eigen::MatrixXd Lt_inverse = Lt.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(pair.n, pair.n));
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

// The contraction block's constant with X = I: λ I, α² − λ, M̃'s constant part LᵀAL⁻ᵀ, I.
Eigen::MatrixXd fixed_shape_base(const NormalisedPair& pair, double lambda) {
  const Eigen::Index n = pair.n, size = 2 * n + 1;
  Eigen::MatrixXd base = Eigen::MatrixXd::Zero(size, size);
  base.topLeftCorner(n, n) = lambda * Eigen::MatrixXd::Identity(n, n);
  base(n, n) = pair.alpha2 - lambda;
  base.bottomLeftCorner(n, n) = pair.A_normalised;
  base.topRightCorner(n, n) = pair.A_normalised.transpose();
  base.bottomRightCorner(n, n).setIdentity();
  return base;
}

// One SDP: λ fixed (lambda has a value) or a variable (joint).
Candidate solve_normalised(const NormalisedPair& pair, std::optional<double> lambda, double margin) {
  const Eigen::Index n = pair.n, p = pair.p;
  const int num_f = static_cast<int>(p * n);
  const int t_index = num_f;
  const int lambda_index = num_f + 1;

  SdpProblem problem;
  problem.num_variables = num_f + 1 + (lambda ? 0 : 1);
  problem.objective = Eigen::VectorXd::Zero(problem.num_variables);
  problem.objective(t_index) = 1.0;
  {  // input bound, size n + p
    LmiBlock block;
    const Eigen::Index size = n + p;
    block.constant = -margin * Eigen::MatrixXd::Identity(size, size);
    for (Eigen::Index i = 0; i < p; ++i)
      for (Eigen::Index l = 0; l < n; ++l)
        block.terms.emplace_back(static_cast<int>(i * n + l), symmetric_unit(size, n + i, l));
    block.terms.emplace_back(t_index, Eigen::MatrixXd::Identity(size, size));
    problem.blocks.push_back(std::move(block));
  }
  // Contraction, size 2n + 1, one per representative vertex.
  const Eigen::Index size = 2 * n + 1;
  LmiTerms shared_terms;
  add_gain_terms(shared_terms, pair.Bw_normalised, size, 0);
  if (!lambda) {
    Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
    term.topLeftCorner(n, n).setIdentity();
    term(n, n) = -1.0;
    shared_terms.emplace_back(lambda_index, std::move(term));
  }
  const Eigen::MatrixXd base = fixed_shape_base(pair, lambda.value_or(0.0));
  for (const Eigen::VectorXd& beta : pair.beta) problem.blocks.push_back(vertex_block(base, beta, margin, shared_terms));

  const SdpSolution solution = solve_sdp(problem);
  Candidate candidate;
  if (solution.status == SdpStatus::infeasible) {
    candidate.certified_infeasible = true;
    return candidate;
  }
  if (solution.status == SdpStatus::failed || solution.status == SdpStatus::unbounded) return candidate;
  candidate.has_point = true;
  candidate.F_normalised = gain_from(p, n, 0, solution.y);
  candidate.lambda = lambda ? *lambda : solution.y(lambda_index);
  candidate.r = candidate.F_normalised.size() == 0
                    ? 0.0
                    : Eigen::JacobiSVD<Eigen::MatrixXd>(candidate.F_normalised).singularValues()(0);
  return candidate;
}

// Back to the grid frame, back off r and re-check. Sets `result` when it passes.
bool certify(const SimilarityInput& system, const Eigen::MatrixXd& D, const NormalisedPair& pair, double epsilon_to,
             const Candidate& candidate, PairSimilarity& result, std::string& last_failure) {
  if (!candidate.has_point) return false;
  const Eigen::MatrixXd F = candidate.F_normalised * pair.L.transpose() / pair.epsilon_from;
  // The exact smallest r for this F: ε_i ‖F L⁻ᵀ‖₂ (recomputed from F, not the solver's t).
  const Eigen::MatrixXd FL = pair.L.triangularView<Eigen::Lower>().solve(F.transpose()).transpose();
  const double r_exact =
      F.size() == 0 ? 0.0 : pair.epsilon_from * Eigen::JacobiSVD<Eigen::MatrixXd>(FL).singularValues()(0);
  const double r = backed_off_radius(r_exact);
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

// The joint SDP (λ a variable) up the margin ladder. True when a point passed; false with
// `certified_infeasible` when CSDP claims infeasibility (not final in `automatic`: the grid
// double-checks the claim; a wrong claim would cost optimality only, never soundness).
bool joint_search(const SimilarityInput& system, const Eigen::MatrixXd& D, const NormalisedPair& pair,
                  double epsilon_to, PairSimilarity& result, std::string& last_failure) {
  for (const double margin : margin_ladder) {
    const Candidate candidate = solve_normalised(pair, std::nullopt, margin);
    ++result.sdp_solves;
    if (candidate.certified_infeasible) {
      last_failure = "the LMIs are infeasible (solver certificate)";
      return false;
    }
    if (certify(system, D, pair, epsilon_to, candidate, result, last_failure)) return true;
  }
  return false;
}

}  // namespace

PairSimilarity quantify_pair(const SimilarityInput& system, const Eigen::MatrixXd& D, double epsilon_from,
                             double epsilon_to, LambdaSearch search) {
  validate_similarity_system(system);
  validate_weighting_matrix(system, D);
  if (!(epsilon_from > 0.0) || !(epsilon_to > 0.0) || !std::isfinite(epsilon_from) || !std::isfinite(epsilon_to))
    throw Error("similarity: epsilon must be finite and > 0, got " + similarity_text(epsilon_from) + " and " +
                similarity_text(epsilon_to));
  const NormalisedPair pair = normalise(system, D, epsilon_from, epsilon_to);
  PairSimilarity result;
  result.F = Eigen::MatrixXd::Zero(system.Bw.cols(), system.A.rows());
  std::string last_failure = "the SDP returned no point";

  if (search != LambdaSearch::grid) {
    if (joint_search(system, D, pair, epsilon_to, result, last_failure)) return result;
    if (search == LambdaSearch::joint) {
      result.failure = last_failure;
      return result;
    }
  }
  // The grid once at the smallest margin (r(λ) is convex for fixed D); if its best points fail
  // the re-check, re-solve only at their λ with larger margins.
  const LambdaGrid grid{pair.alpha2, system.lambda_grid, golden_iterations, LambdaBracket::grid_neighbours};
  const std::vector<Candidate> candidates = lambda_search<Candidate>(
      grid,
      [&](double lambda) {
        ++result.sdp_solves;
        return solve_normalised(pair, lambda, margin_ladder[0]);
      },
      [](const Candidate& c) { return c.r; });
  if (candidates.empty() || !candidates.front().has_point) {
    result.failure = "the LMIs are infeasible for every lambda on the grid";
    return result;
  }
  const bool passed = certify_on_ladder(
      candidates, grid_candidates_checked,
      [&](double lambda, double margin) {
        ++result.sdp_solves;
        return solve_normalised(pair, lambda, margin);
      },
      [&](const Candidate& c) { return certify(system, D, pair, epsilon_to, c, result, last_failure); });
  if (!passed) result.failure = last_failure;
  return result;
}

}  // namespace mlsr
