// check_pair: the solver-independent re-check of a pair's certificate. See
// similarity_check.hpp.
#include "synth/relation/similarity_check.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "common/core/error.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/spec/relation.hpp"

namespace mlsr {

namespace {

// Relative tolerance of the sampled implications: far below any margin the
// SDP leaves, far above rounding in the norms.
constexpr double sample_tolerance = 1e-9;

std::string describe(const char* what, double value) {
  std::ostringstream out;
  out << what << " " << value;
  return out.str();
}

}  // namespace

BlockEigen block_eigen(const Eigen::MatrixXd& block) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(block, Eigen::EigenvaluesOnly);
  const double norm = block.norm();  // Frobenius ≥ spectral
  return {solver.eigenvalues().minCoeff(),
          64.0 * static_cast<double>(block.rows()) * unit_roundoff * norm};
}

Eigen::MatrixXd deviation_vertices(const Eigen::VectorXd& cell_widths) {
  std::vector<int> dims;
  for (int d = 0; d < cell_widths.size(); ++d)
    if (cell_widths(d) > 0.0) dims.push_back(d);
  if (dims.size() > 20) throw Error("similarity: 2^" + std::to_string(dims.size()) +
                                    " vertices of the deviation set are too many");
  const long count = 1L << dims.size();
  Eigen::MatrixXd vertices = Eigen::MatrixXd::Zero(cell_widths.size(), count);
  for (long mask = 0; mask < count; ++mask)
    for (std::size_t k = 0; k < dims.size(); ++k) {
      const int d = dims[k];
      vertices(d, mask) = ((mask >> k) & 1L) ? 0.5 * cell_widths(d) : -0.5 * cell_widths(d);
    }
  return vertices;
}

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

std::vector<Eigen::VectorXd> ellipsoid_boundary_points(const Eigen::MatrixXd& D, double epsilon,
                                                       const std::vector<Eigen::VectorXd>& directions, int samples,
                                                       std::uint64_t seed) {
  const Eigen::Index n = D.rows();
  const Eigen::LLT<Eigen::MatrixXd> cholesky(D);
  if (cholesky.info() != Eigen::Success) throw Error("ellipsoid_boundary_points: D is not positive definite");
  const Eigen::MatrixXd L = cholesky.matrixL();
  const Eigen::MatrixXd L_inverse_transpose =
      L.transpose().triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(n, n));
  std::vector<Eigen::VectorXd> units;
  for (Eigen::Index k = 0; k < n; ++k) {
    units.push_back(Eigen::VectorXd::Unit(n, k));
    units.push_back(-Eigen::VectorXd::Unit(n, k));
  }
  units.insert(units.end(), directions.begin(), directions.end());
  std::mt19937_64 generator(seed);
  std::normal_distribution<double> normal;
  for (int s = 0; s < samples; ++s) {
    Eigen::VectorXd u(n);
    for (Eigen::Index k = 0; k < n; ++k) u(k) = normal(generator);
    if (u.norm() > 0.0) units.push_back(u.normalized());
  }
  std::vector<Eigen::VectorXd> points;
  points.reserve(units.size());
  for (const Eigen::VectorXd& u : units) points.push_back(epsilon * (L_inverse_transpose * u));
  return points;
}

InvarianceCheck check_ellipsoid_invariance(const Eigen::MatrixXd& D, const Eigen::MatrixXd& M,
                                           const Eigen::MatrixXd& shifts, double lambda, double corner,
                                           double target, const std::vector<Eigen::VectorXd>& boundary_points) {
  InvarianceCheck check;
  const Eigen::Index n = D.rows();
  const Eigen::MatrixXd DM = D * M;
  check.min_eigenvalue = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd block = Eigen::MatrixXd::Zero(2 * n + 1, 2 * n + 1);
  for (Eigen::Index v = 0; v < shifts.cols(); ++v) {
    const Eigen::VectorXd Dv = D * shifts.col(v);
    block.setZero();
    block.topLeftCorner(n, n) = lambda * D;
    block(n, n) = corner;
    block.bottomLeftCorner(n, n) = DM;
    block.topRightCorner(n, n) = DM.transpose();
    block.block(n + 1, n, n, 1) = Dv;
    block.block(n, n + 1, 1, n) = Dv.transpose();
    block.bottomRightCorner(n, n) = D;
    const BlockEigen eigen = block_eigen(block);
    check.min_eigenvalue = std::min(check.min_eigenvalue, eigen.min_eigenvalue);
    if (eigen.min_eigenvalue < -eigen.slack) {
      check.reason = describe("invariance (contraction) LMI violated at a vertex: minimum eigenvalue", eigen.min_eigenvalue);
      return check;
    }
  }
  for (const Eigen::VectorXd& e : boundary_points) {
    const Eigen::VectorXd image = M * e;
    for (Eigen::Index v = 0; v < shifts.cols(); ++v) {
      const Eigen::VectorXd next = image + shifts.col(v);
      check.worst_ratio = std::max(check.worst_ratio, std::sqrt(std::max(0.0, next.dot(D * next))) / target);
    }
  }
  if (check.worst_ratio > 1.0 + sample_tolerance) {
    check.reason = describe("invariance (contraction) violated on a boundary sample: |e+|_D / target =", check.worst_ratio);
    return check;
  }
  check.passed = true;
  return check;
}

PairCheck check_pair(const SimilarityInput& system, const Eigen::MatrixXd& D,
                     double epsilon_from, double epsilon_to, const Eigen::MatrixXd& F,
                     double lambda, double r, int boundary_samples) {
  PairCheck check;
  const auto n = system.A.rows();
  const auto p = system.Bw.cols();
  auto fail = [&check](std::string reason) {
    check.passed = false;
    check.reason = std::move(reason);
    return check;
  };
  if (D.rows() != n || D.cols() != n || F.rows() != p || F.cols() != n)
    return fail("sizes of D or F do not match the system");
  if (!D.allFinite() || !F.allFinite() || !std::isfinite(lambda) || !std::isfinite(r) || r < 0.0)
    return fail("non-finite D, F, lambda or r");
  if (const WeightingDefect defect = weighting_matrix_defect(D, system.C); defect != WeightingDefect::none)
    return fail(std::string("D ") + weighting_defect_text(defect));
  if (!(epsilon_from > 0.0) || !(epsilon_to > 0.0)) return fail("epsilon must be positive");
  const double alpha = epsilon_to / epsilon_from;
  const double alpha2 = alpha * alpha;
  if (!(lambda > 0.0 && lambda < alpha2))
    return fail(describe("lambda outside (0, alpha^2):", lambda));

  // Input bound: [[D/ε², Fᵀ], [F, r² I]] ⪰ 0.
  Eigen::MatrixXd input_block(n + p, n + p);
  input_block << D / (epsilon_from * epsilon_from), F.transpose(), F,
      r * r * Eigen::MatrixXd::Identity(p, p);
  const BlockEigen input_eigen = block_eigen(input_block);
  check.min_eigenvalue_input = input_eigen.min_eigenvalue;
  if (input_eigen.min_eigenvalue < -input_eigen.slack)
    return fail(describe("input-bound LMI violated: minimum eigenvalue", input_eigen.min_eigenvalue));

  // Contraction, for every vertex β of B (e⁺ = M x − β: the shifts are −β, the same symmetric set).
  const Eigen::MatrixXd closed_loop = system.A + system.Bw * F;
  const Eigen::MatrixXd vertices = deviation_vertices(system.cell_widths);
  std::vector<Eigen::VectorXd> extra;
  {
    // The direction of the largest shift, where the input bound is tight.
    const Eigen::MatrixXd L = Eigen::LLT<Eigen::MatrixXd>(D).matrixL();
    const Eigen::MatrixXd L_inverse_transpose =
        L.transpose().triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(n, n));
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(F * L_inverse_transpose, Eigen::ComputeFullV);
    extra.push_back(svd.matrixV().col(0));
    extra.push_back(-svd.matrixV().col(0));
  }
  const std::vector<Eigen::VectorXd> points =
      ellipsoid_boundary_points(D, epsilon_from, extra, boundary_samples, 20240521);  // fixed: reproducible
  const InvarianceCheck invariance = check_ellipsoid_invariance(
      D, closed_loop, -vertices, lambda, (alpha2 - lambda) * epsilon_from * epsilon_from, alpha * epsilon_from, points);
  check.min_eigenvalue_contraction = invariance.min_eigenvalue;
  check.worst_contraction_ratio = invariance.worst_ratio;
  if (!invariance.passed) return fail(invariance.reason);

  // The input bound's implication on the same boundary points.
  for (const Eigen::VectorXd& x : points) {
    const double shift = (F * x).norm();
    const double input_ratio = r > 0.0 ? shift / r : (shift > 0.0 ? std::numeric_limits<double>::infinity() : 0.0);
    check.worst_input_ratio = std::max(check.worst_input_ratio, input_ratio);
  }
  if (check.worst_input_ratio > 1.0 + sample_tolerance)
    return fail(describe("input bound violated on a boundary sample: |F x| / r =", check.worst_input_ratio));
  check.passed = true;
  return check;
}

}  // namespace mlsr
