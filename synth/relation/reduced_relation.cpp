// quantify_reduced_relation and its re-check. See reduced_relation.hpp and docs/reduction.md.
#include "synth/relation/reduced_relation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "common/core/error.hpp"
#include "synth/lmi/invariant_ellipsoid.hpp"
#include "synth/lmi/margin_ladder.hpp"
#include "synth/relation/reduced_relation_box.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_check.hpp"

namespace mlsr {
namespace {

constexpr double dropped_generator_threshold = 1e-12;  // relative to the largest generator / centre
constexpr int max_generators = 12;                      // 4096 vertices
constexpr int golden_iterations = 12;
constexpr std::size_t candidates_checked = 5;

std::string text(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

// ‖M‖_D, the norm induced by eᵀDe: ‖Lᵀ M L⁻ᵀ‖₂ with D = L Lᵀ.
double induced_norm(const Eigen::MatrixXd& M, const Eigen::MatrixXd& D) {
  const Eigen::LLT<Eigen::MatrixXd> llt(D);
  const Eigen::MatrixXd Lt = llt.matrixU();
  const Eigen::MatrixXd Lt_inv = Lt.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(D.rows(), D.cols()));
  return Eigen::JacobiSVD<Eigen::MatrixXd>(Lt * M * Lt_inv).singularValues()(0);
}

double dropped_norm(const DisturbanceZonotope& z, const Eigen::MatrixXd& D) {
  double rho = 0.0;
  for (Eigen::Index g = 0; g < z.dropped.cols(); ++g)
    rho += std::sqrt(std::max(0.0, z.dropped.col(g).dot(D * z.dropped.col(g))));
  return rho;
}

// The ε_core of the LMI for a final ε: ε − ρ/(1 − κ). Negative when the allowance does not fit.
double core_epsilon(const ReducedModel& m, const ReducedRelation& rel, const DisturbanceZonotope& z) {
  if (z.dropped.cols() == 0) return rel.epsilon;
  const double rho = dropped_norm(z, rel.set.D);
  if (rho == 0.0) return rel.epsilon;
  const double kappa = induced_norm(m.A + m.B * rel.K, rel.set.D);
  if (!(kappa < 1.0)) return -1.0;
  return rel.epsilon - rho / (1.0 - kappa);
}

// From a candidate (normalised by `scale`) to (D, K, ε); then the re-check.
bool certify(const ReducedModel& m, const EllipsoidCandidate& c, double scale, ReducedRelation& rel, std::string& failure) {
  if (!c.has_point) return false;
  const Eigen::MatrixXd X = c.X * (scale * scale);
  const Eigen::LLT<Eigen::MatrixXd> llt(X);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::MatrixXd X_inverse = llt.solve(Eigen::MatrixXd::Identity(X.rows(), X.cols()));
  const Eigen::MatrixXd K = llt.solve((c.Y * (scale * scale)).transpose()).transpose();  // Y X⁻¹
  const Eigen::MatrixXd CXC = m.C * X * m.C.transpose();
  const double output2 = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (CXC + CXC.transpose())).eigenvalues().maxCoeff();
  if (!(output2 > 0.0)) return false;
  double epsilon = std::sqrt(output2);
  Eigen::MatrixXd D = 0.5 * (X_inverse + X_inverse.transpose()) * output2;
  const double factor = repair_output_condition(D, m.C);
  if (factor != 1.0) epsilon *= std::sqrt(factor);  // the same set {eᵀDe ≤ ε²}: scale both
  ReducedRelation trial = rel;
  trial.set = ErrorSet::ellipsoid(D);
  trial.K = K;
  trial.lambda = c.lambda;
  trial.epsilon = epsilon * (1.0 + 1e-7) + 1e-300;
  // Dropped generators: ε + ρ/(1 − κ) (reduced_relation.hpp).
  const DisturbanceZonotope z = disturbance_zonotope(m, Box{rel.reduced_lower, rel.reduced_upper},
                                                     Box{rel.input_lower, rel.input_upper}, rel.truncation_radius);
  if (z.dropped.cols() > 0) {
    const double rho = dropped_norm(z, D);
    if (rho > 0.0) {
      const double kappa = induced_norm(m.A + m.B * K, D);
      if (!(kappa < 1.0)) {
        failure = "the closed loop A + B K_r is not a contraction in the D_r-norm, needed to cover generators below rounding";
        return false;
      }
      trial.epsilon += rho / (1.0 - kappa) * (1.0 + 1e-9);
    }
  }
  const ReducedRelationCheck check = check_reduced_relation(m, trial);
  if (!check.passed) {
    failure = check.reason;
    return false;
  }
  rel = trial;
  return true;
}

}  // namespace

Eigen::MatrixXd DisturbanceZonotope::vertices() const {
  const Eigen::Index g = kept.cols();
  const long count = 1L << g;
  Eigen::MatrixXd v(centre.size(), count);
  for (long mask = 0; mask < count; ++mask) {
    Eigen::VectorXd point = centre;
    for (Eigen::Index l = 0; l < g; ++l) point += ((mask >> l) & 1L) ? kept.col(l) : Eigen::VectorXd(-kept.col(l));
    v.col(mask) = point;
  }
  return v;
}

DisturbanceZonotope disturbance_zonotope(const ReducedModel& m, const Box& reduced_box, const Box& input_box,
                                         double truncation_radius) {
  DisturbanceZonotope z;
  const Eigen::Index n = m.A.rows();
  const Eigen::VectorXd x_mid = 0.5 * (reduced_box.lower + reduced_box.upper);
  const Eigen::VectorXd x_half = 0.5 * (reduced_box.upper - reduced_box.lower);
  const Eigen::VectorXd u_mid = 0.5 * (input_box.lower + input_box.upper);
  const Eigen::VectorXd u_half = 0.5 * (input_box.upper - input_box.lower);
  z.centre = m.state_mismatch * x_mid + m.input_mismatch * u_mid + m.constant_mismatch;
  std::vector<Eigen::VectorXd> generators;
  for (Eigen::Index j = 0; j < x_half.size(); ++j) generators.push_back(m.state_mismatch.col(j) * x_half(j));
  for (Eigen::Index k = 0; k < u_half.size(); ++k) generators.push_back(m.input_mismatch.col(k) * u_half(k));
  // G: (I − PP⁺)Bw = U Σ Vᵀ; every direction with σ_l > 0 (exactly) is kept.
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m.truncated_noise, Eigen::ComputeThinU);
  std::vector<Eigen::VectorXd> basis;
  for (Eigen::Index l = 0; l < svd.singularValues().size(); ++l)
    if (svd.singularValues()(l) > 0.0) basis.push_back(svd.matrixU().col(l) * svd.singularValues()(l));
  z.truncated_rank = static_cast<int>(basis.size());
  z.truncation_basis = Eigen::MatrixXd(n, z.truncated_rank);
  for (int l = 0; l < z.truncated_rank; ++l) {
    z.truncation_basis.col(l) = basis[static_cast<size_t>(l)];
    generators.push_back(basis[static_cast<size_t>(l)] * truncation_radius);
  }
  double scale = z.centre.norm();
  for (const auto& g : generators) scale = std::max(scale, g.norm());
  std::vector<Eigen::VectorXd> kept, dropped;
  for (const auto& g : generators) {
    if (g.norm() == 0.0) continue;
    (g.norm() <= dropped_generator_threshold * scale ? dropped : kept).push_back(g);
  }
  z.kept = Eigen::MatrixXd(n, static_cast<Eigen::Index>(kept.size()));
  for (size_t l = 0; l < kept.size(); ++l) z.kept.col(static_cast<Eigen::Index>(l)) = kept[l];
  z.dropped = Eigen::MatrixXd(n, static_cast<Eigen::Index>(dropped.size()));
  for (size_t l = 0; l < dropped.size(); ++l) z.dropped.col(static_cast<Eigen::Index>(l)) = dropped[l];
  return z;
}

ReducedRelation quantify_reduced_relation(const ReducedModel& m, const Box& reduced_box, const Box& input_box,
                                          double truncation_budget, const ReducedRelationOptions& options) {
  if (options.shape == RelationShape::box)
    return quantify_reduced_box(m, reduced_box, input_box, truncation_budget, options);
  const std::string where = options.source + ": [reduction]";
  ReducedRelation rel;
  rel.reduced_lower = reduced_box.lower;
  rel.reduced_upper = reduced_box.upper;
  rel.input_lower = input_box.lower;
  rel.input_upper = input_box.upper;
  const Eigen::Index n = m.A.rows();
  {
    const DisturbanceZonotope probe = disturbance_zonotope(m, reduced_box, input_box, 1.0);
    rel.truncation_radius = truncation_radius_for(truncation_budget, probe.truncated_rank);
    rel.delta = truncation_probability(rel.truncation_radius, probe.truncated_rank);
  }
  const DisturbanceZonotope z = disturbance_zonotope(m, reduced_box, input_box, rel.truncation_radius);
  rel.truncation_basis = z.truncation_basis;
  rel.centre = z.centre;
  rel.generators = z.kept;
  if (z.kept.cols() > max_generators)
    throw Error(where + ": the disturbance set of the error has " + std::to_string(z.kept.cols()) +
                " generators (2^" + std::to_string(z.kept.cols()) + " vertices), more than the " +
                std::to_string(max_generators) + " mlsr handles; use a projection whose complement (I − PP⁺)Bw has "
                "lower rank, or fewer inputs");

  // The exact case: d ≡ 0 (up to dropped rounding): R_r = {e = 0} … or e within the allowance.
  if (z.kept.cols() == 0 && z.centre.norm() == 0.0) {
    rel.K = Eigen::MatrixXd::Zero(m.B.cols(), n);
    rel.lambda = 0.5;
    rel.set = ErrorSet::ellipsoid(m.C.transpose() * m.C + Eigen::MatrixXd::Identity(n, n));
    rel.epsilon = 0.0;
    if (z.dropped.cols() > 0) {
      // A contraction norm for A: D solves AᵀDA − D = −I (needs A stable).
      Eigen::MatrixXd Dl = Eigen::MatrixXd::Identity(n, n);
      for (int it = 0; it < 10000; ++it) {
        const Eigen::MatrixXd next = m.A.transpose() * Dl * m.A + Eigen::MatrixXd::Identity(n, n);
        if ((next - Dl).norm() <= 1e-14 * next.norm()) break;
        Dl = next;
      }
      repair_output_condition(Dl, m.C);
      rel.set = ErrorSet::ellipsoid(0.5 * (Dl + Dl.transpose()));
      const double kappa = induced_norm(m.A, rel.set.D);
      if (!(kappa < 1.0))
        throw Error(where + ": the error dynamics is not contractive and the disturbance is only rounding noise; "
                    "give a projection for which (I − PP⁺)Bw and the mismatches are exactly 0, or a stable A");
      rel.epsilon = dropped_norm(z, rel.set.D) / (1.0 - kappa) * (1.0 + 1e-9);
    }
    const ReducedRelationCheck check = check_reduced_relation(m, rel);
    ensure(check.passed, "the exact reduction failed its own check: " + check.reason);
    return rel;
  }

  const Eigen::MatrixXd raw = z.vertices();
  const double scale = std::max(raw.colwise().norm().maxCoeff(), 1e-300);
  const Eigen::MatrixXd vertices = raw / scale;
  // The interface's share of U: |K_r,k e| ≤ share × half-width of U_k over R_r (normalised).
  const Eigen::VectorXd input_excursion =
      (options.interface_share > 0.0 ? options.interface_share : std::numeric_limits<double>::infinity()) *
      0.5 * (input_box.upper - input_box.lower) / scale;

  InvariantEllipsoidProblem sdp;
  sdp.A = m.A;
  sdp.B = m.B;
  sdp.C = m.C;
  sdp.vertices = vertices;
  sdp.excursion = input_excursion;
  sdp.lambda_grid = options.lambda_grid;
  sdp.golden_iterations = golden_iterations;
  const std::vector<EllipsoidCandidate> candidates = invariant_ellipsoid_search(sdp, margin_ladder[0], rel.sdp_solves);
  if (candidates.empty() || !candidates.front().has_point)
    throw Error(where + ": the reduction LMI is infeasible for every λ: no ellipsoid of the error e = x − P x_r − c "
                "is invariant under its disturbance set (the mismatches over the box of x_r and U plus the truncated "
                "noise); what would work: a projection P closer to an invariant subspace of A (AP ≈ PA_r), a smaller "
                "[state_space] box of x_r, a larger reduction.truncation budget, a larger reduction.interface_share (room for K_r e "
                "inside U), shape = \"box\", or an A + BK_r that can be made contractive");
  std::string failure = "no candidate passed the re-check";
  const bool passed = certify_on_ladder(
      candidates, candidates_checked,
      [&](double lambda, double margin) {
        ++rel.sdp_solves;
        return invariant_ellipsoid_at(sdp, lambda, margin);
      },
      [&](const EllipsoidCandidate& c) { return certify(m, c, scale, rel, failure); });
  if (passed) return rel;
  throw Error(where + ": the reduction LMI has solver points but none passed the independent re-check (" + failure +
              "); try a larger reduction.truncation budget or a smaller box of x_r");
}

ReducedRelationCheck check_reduced_relation(const ReducedModel& m, const ReducedRelation& rel, int boundary_samples) {
  if (rel.set.shape == RelationShape::box) return check_reduced_box(m, rel, boundary_samples);
  ReducedRelationCheck check;
  auto fail = [&check](std::string reason) {
    check.passed = false;
    check.reason = std::move(reason);
    return check;
  };
  const Eigen::Index n = m.A.rows();
  const Eigen::MatrixXd& D = rel.set.D;
  if (D.rows() != n || D.cols() != n || rel.K.rows() != m.B.cols() || rel.K.cols() != n)
    return fail("sizes of D_r or K_r do not match the model");
  if (!D.allFinite() || !rel.K.allFinite() || !std::isfinite(rel.epsilon) || rel.epsilon < 0.0)
    return fail("non-finite D_r, K_r or ε_r");
  if (const WeightingDefect defect = weighting_matrix_defect(D, m.C); defect != WeightingDefect::none)
    return fail(std::string("D_r ") + weighting_defect_text(defect));
  // δ_r from the radius, recomputed.
  const DisturbanceZonotope z = disturbance_zonotope(m, Box{rel.reduced_lower, rel.reduced_upper},
                                                     Box{rel.input_lower, rel.input_upper}, rel.truncation_radius);
  if (rel.delta < truncation_probability(rel.truncation_radius, z.truncated_rank))
    return fail("δ_r = " + text(rel.delta) + " is below the truncation probability of its radius");
  if (z.kept.cols() > max_generators) return fail("too many generators");
  check.core_epsilon = core_epsilon(m, rel, z);
  if (check.core_epsilon < 0.0) return fail("the allowance for generators below rounding does not fit into ε_r");
  const double eps = check.core_epsilon;
  const Eigen::MatrixXd M = m.A + m.B * rel.K;
  const Eigen::MatrixXd vertices = z.vertices();
  if (eps == 0.0) {
    // R_r = {0}: invariant iff every vertex is 0.
    if (vertices.size() > 0 && vertices.cwiseAbs().maxCoeff() > 0.0)
      return fail("ε_r = 0 but the disturbance set is not {0}");
    check.passed = true;
    return check;
  }
  if (!(rel.lambda > 0.0 && rel.lambda < 1.0)) return fail("λ outside (0, 1)");
  // The λ-LMI at every vertex and the sampled implication on eᵀDe = ε² (similarity_check.hpp).
  const InvarianceCheck invariance = check_ellipsoid_invariance(
      D, M, vertices, rel.lambda, (1.0 - rel.lambda) * eps * eps, eps,
      ellipsoid_boundary_points(D, eps, {}, boundary_samples, 20240522));
  check.min_eigenvalue = invariance.min_eigenvalue;
  check.worst_ratio = invariance.worst_ratio;
  if (!invariance.passed) return fail(invariance.reason);
  check.passed = true;
  return check;
}

}  // namespace mlsr
