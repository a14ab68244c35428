// make_reduced_model, reduced_model_spec and the truncation probability. See
// reduction.hpp and docs/reduction.md.
#include "common/reduction/reduction.hpp"
#include "common/spec/relation.hpp"

#include <cmath>
#include <limits>
#include <sstream>

#include "common/core/error.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"

namespace mlsr {
namespace {

std::string text(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

// Solves W = A W Aᵀ + M (discrete Lyapunov) by the Kronecker form; A must be stable.
Eigen::MatrixXd discrete_lyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& M) {
  const Eigen::Index n = A.rows();
  Eigen::MatrixXd K = Eigen::MatrixXd::Identity(n * n, n * n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) K.block(i * n, j * n, n, n) -= A(i, j) * A;
  // vec(A W Aᵀ) = (A ⊗ A) vec(W) (column-major vec).
  const Eigen::VectorXd vecM = Eigen::Map<const Eigen::VectorXd>(M.data(), n * n);
  const Eigen::VectorXd vecW = K.partialPivLu().solve(vecM);
  Eigen::MatrixXd W = Eigen::Map<const Eigen::MatrixXd>(vecW.data(), n, n);
  return 0.5 * (W + W.transpose());
}

// A symmetric square-root factor L with L Lᵀ = W (negative eigenvalues from rounding clamped to 0).
Eigen::MatrixXd psd_factor(const Eigen::MatrixXd& W) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(W);
  return eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}

// Balanced truncation of (A, [B Bw], C): the span of the r dominant balanced
// coordinates, as an orthonormal basis (each column's largest entry positive).
Eigen::MatrixXd balanced_projection(const ReducedModel& m, int r, const std::string& where) {
  const Eigen::Index n = m.A.rows();
  if (n > 40) throw Error(where + ": automatic reduction supports n ≤ 40; give reduction.projection");
  const Eigen::VectorXcd eigenvalues = m.A.eigenvalues();
  double radius = 0.0;
  for (Eigen::Index k = 0; k < eigenvalues.size(); ++k) radius = std::max(radius, std::abs(eigenvalues(k)));
  if (!(radius < 1.0))
    throw Error(where + ": balanced truncation needs a stable A (spectral radius " + text(radius) +
                " ≥ 1); give the embedding explicitly as reduction.projection (n×r)");
  Eigen::MatrixXd G(n, m.B.cols() + m.Bw.cols());
  G << m.B, m.Bw;
  const Eigen::MatrixXd Wc = discrete_lyapunov(m.A, G * G.transpose());
  const Eigen::MatrixXd Wo = discrete_lyapunov(m.A.transpose(), m.C.transpose() * m.C);
  const Eigen::MatrixXd Lc = psd_factor(Wc), Lo = psd_factor(Wo);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Lo.transpose() * Lc, Eigen::ComputeFullV);
  const Eigen::VectorXd hankel = svd.singularValues();
  if (!(hankel(r - 1) > 1e-12 * hankel(0)))
    throw Error(where + ": only " + std::to_string((hankel.array() > 1e-12 * hankel(0)).count()) +
                " balanced coordinates are both reachable and observable, fewer than dimension = " +
                std::to_string(r) + "; use a smaller dimension or give reduction.projection");
  Eigen::MatrixXd T_inverse(n, r);
  for (int l = 0; l < r; ++l) T_inverse.col(l) = Lc * svd.matrixV().col(l) / std::sqrt(hankel(l));
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(T_inverse);
  Eigen::MatrixXd P = qr.householderQ() * Eigen::MatrixXd::Identity(n, r);
  for (int l = 0; l < r; ++l) {
    Eigen::Index at = 0;
    P.col(l).cwiseAbs().maxCoeff(&at);
    if (P(at, l) < 0) P.col(l) *= -1.0;
  }
  return P;
}

}  // namespace

ReducedModel make_reduced_model(const ModelSpec& full, const ReductionSpec& spec, const Box& input_space,
                                const std::string& source) {
  ReducedModel m;
  const Eigen::Index n = full.A.rows();
  m.A = full.A;
  m.B = full.B;
  m.C = full.C;
  normalise_noise(full, m.Bw, m.a);
  const std::string key = spec.projection ? "reduction.projection" : "reduction.dimension";
  const std::string where = source + ": key '" + key + "'";

  // The offset: given, or the equilibrium of the mid-range input.
  if (spec.offset) {
    if (spec.offset->size() != n)
      throw Error(source + ": key 'reduction.offset': has " + std::to_string(spec.offset->size()) +
                  " entries; expected " + std::to_string(n) + " (state dimension of model.A)");
    m.c = *spec.offset;
  } else {
    const Eigen::VectorXd u_mid = 0.5 * (input_space.lower + input_space.upper);
    const Eigen::MatrixXd I_minus_A = Eigen::MatrixXd::Identity(n, n) - m.A;
    Eigen::FullPivLU<Eigen::MatrixXd> lu(I_minus_A);
    if (!lu.isInvertible())
      throw Error(source + ": key 'reduction.offset': missing, and I − A is singular, so the model has no unique "
                  "equilibrium to use as the offset; give reduction.offset (a state c, n entries)");
    m.c = lu.solve(m.a + m.B * u_mid);
  }

  if (spec.projection) {
    m.P = *spec.projection;
    m.method = "given";
    if (m.P.rows() != n)
      throw Error(where + ": is " + std::to_string(m.P.rows()) + "×" + std::to_string(m.P.cols()) + "; expected " +
                  std::to_string(n) + " rows (n = state dimension of model.A) and r < n columns");
    if (m.P.cols() < 1 || m.P.cols() >= n)
      throw Error(where + ": has " + std::to_string(m.P.cols()) + " columns; expected a reduced dimension r with 1 ≤ r < " +
                  std::to_string(n));
  } else {
    if (spec.dimension < 1 || spec.dimension >= n)
      throw Error(where + ": is " + std::to_string(spec.dimension) + "; expected an integer r with 1 ≤ r < " +
                  std::to_string(n) + " (the state dimension)");
    m.P = balanced_projection(m, spec.dimension, where);
    m.method = "balanced truncation";
  }
  const Eigen::Index r = m.P.cols();
  if (!m.P.allFinite()) throw Error(where + ": has non-finite entries; expected a finite n×r matrix");
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m.P);
  const Eigen::VectorXd sv = svd.singularValues();
  if (!(sv(r - 1) > 1e-10 * sv(0))) {
    throw Error(where + ": P does not have full column rank (singular values from " + text(sv(0)) + " down to " +
                text(sv(r - 1)) + "); expected r = " + std::to_string(r) +
                " linearly independent columns, e.g. unit vectors of the kept coordinates");
  }
  const Eigen::MatrixXd PtP = m.P.transpose() * m.P;
  m.P_pinv = PtP.ldlt().solve(m.P.transpose());

  m.A_r = m.P_pinv * m.A * m.P;
  m.B_r = m.P_pinv * m.B;
  m.a_r = m.P_pinv * (m.a + m.A * m.c - m.c);
  m.Bw_r = m.P_pinv * m.Bw;
  m.C_r = m.C * m.P;
  m.output_offset = m.C * m.c;
  const Eigen::MatrixXd AP_minus_PAr = m.A * m.P - m.P * m.A_r;
  m.Q = -m.B.completeOrthogonalDecomposition().pseudoInverse() * AP_minus_PAr;
  const Eigen::MatrixXd complement = Eigen::MatrixXd::Identity(n, n) - m.P * m.P_pinv;
  m.state_mismatch = AP_minus_PAr + m.B * m.Q;
  m.input_mismatch = m.B - m.P * m.B_r;
  m.constant_mismatch = complement * (m.a + m.A * m.c - m.c);
  m.truncated_noise = complement * m.Bw;

  // The grid of x_r needs a regular reduced noise covariance.
  const Eigen::MatrixXd covariance = m.Bw_r * m.Bw_r.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(covariance);
  const double scale = std::max(eig.eigenvalues().cwiseAbs().maxCoeff(), 1e-300);
  if (!(eig.eigenvalues().minCoeff() > 1e-12 * scale) || !(eig.eigenvalues().maxCoeff() > 0.0)) {
    std::ostringstream s;
    s << where << ": the reduced noise covariance P⁺ Bw Σ Bwᵀ P⁺ᵀ is singular (eigenvalues";
    for (Eigen::Index k = 0; k < eig.eigenvalues().size(); ++k) s << " " << eig.eigenvalues()(k);
    s << "), so the grid of x_r has a noiseless axis; expected P whose columns all see noise (e.g. keep "
         "coordinates that the noise Bw reaches directly), or a smaller reduced dimension";
    throw Error(s.str());
  }
  m.noise_factor = Eigen::LLT<Eigen::MatrixXd>(covariance).matrixL();
  return m;
}

ModelSpec reduced_model_spec(const ReducedModel& m) {
  ModelSpec s;
  const Eigen::Index r = m.A_r.rows();
  s.A = m.A_r;
  s.B = m.B_r;
  s.C = m.C_r;
  s.Bw = m.noise_factor;
  s.offset = m.a_r;
  s.noise_mean = Eigen::VectorXd::Zero(r);
  s.noise_cov = Eigen::MatrixXd::Identity(r, r);
  return s;
}

double truncation_probability(double radius, int k) {
  if (k <= 0) return 0.0;
  if (!(radius > 0.0)) return 1.0;
  // 1 − (1 − e)^k with e = P(|N(0,1)| > z) = erfc(z/√2), without cancellation.
  const double e = std::erfc(radius / std::sqrt(2.0));
  const double exact = -std::expm1(static_cast<double>(k) * std::log1p(-std::min(e, 1.0)));
  // erfc, log1p and expm1 are accurate to a few ulps: a relative 1e-12 up is safe.
  return std::min(1.0, exact * (1.0 + 1e-12) + std::numeric_limits<double>::denorm_min());
}

double truncation_radius_for(double budget, int k) {
  if (k <= 0) return 0.0;
  if (!(budget > 0.0 && budget < 1.0)) throw Error("truncation budget must lie in (0, 1), got " + text(budget));
  double low = 0.0, high = 1.0;
  while (truncation_probability(high, k) > budget) high *= 2.0;
  for (int it = 0; it < 200 && high - low > 1e-10 * high; ++it) {
    const double mid = 0.5 * (low + high);
    (truncation_probability(mid, k) > budget ? low : high) = mid;
  }
  return high;  // truncation_probability(high, k) ≤ budget
}

}  // namespace mlsr

namespace mlsr {

Problem reduced_grid_problem(const Problem& problem, const ReducedModel& model) {
  Problem p = problem;
  p.reduction.reset();
  p.model = reduced_model_spec(model);
  for (Region& region : p.regions) {
    region.box.lower -= model.output_offset;
    region.box.upper -= model.output_offset;
  }
  if (p.initial_state) p.initial_state = model.reduce(*p.initial_state);
  for (Eigen::VectorXd& x0 : p.verify.initial_states) x0 = model.reduce(x0);
  return p;
}

}  // namespace mlsr

namespace mlsr {

bool in_reduced_relation(const ReducedRelation& relation, const Eigen::VectorXd& e, double state_scale,
                         double* distance2) {
  const ErrorSet& set = relation.set;  // the relation's one membership rule
  const double d2 = gauge_squared(set, e);
  if (distance2) *distance2 = d2;
  return within(set, d2, relation.epsilon, state_scale);
}

OutputSet composed_output_set(const OutputSet& grid_set, const ReducedRelation* relation, const Eigen::MatrixXd& C) {
  if (!relation) return grid_set;
  if (relation->set.shape == RelationShape::ellipsoid) return enlarged(grid_set, relation->epsilon);  // C(ε_r S) ⊆ ball ε_r
  return minkowski_sum(grid_set, output_set(relation->set, C, relation->epsilon));
}

Eigen::MatrixXd composed_delta(const Eigen::MatrixXd& grid_delta, const ReducedRelation* relation) {
  if (!relation) return grid_delta;
  return (grid_delta.array() + relation->delta).min(1.0).matrix();
}

}  // namespace mlsr
