#include "common/spec/relation.hpp"

#include <algorithm>
#include <cmath>

#include "common/core/error.hpp"

namespace mlsr {

const char* relation_shape_name(RelationShape shape) {
  return shape == RelationShape::box ? "box" : "ellipsoid";
}

std::optional<RelationShape> parse_relation_shape(const std::string& name) {
  if (name == "ellipsoid") return RelationShape::ellipsoid;
  if (name == "box") return RelationShape::box;
  return std::nullopt;
}

ErrorSet ErrorSet::ellipsoid(const Eigen::MatrixXd& D) {
  ErrorSet s;
  s.shape = RelationShape::ellipsoid;
  s.D = D;
  s.rounding_norm = D.norm();
  return s;
}

ErrorSet ErrorSet::box_set(const Eigen::VectorXd& w) {
  if (w.size() == 0 || !w.allFinite() || !(w.array() > 0.0).all())
    throw Error("relation: a box error set needs finite half-widths w > 0");
  ErrorSet s;
  s.shape = RelationShape::box;
  s.box = w;
  const double smallest = w.minCoeff();
  s.rounding_norm = 1.0 / (smallest * smallest);
  return s;
}

bool same_error_set(const ErrorSet& a, const ErrorSet& b) {
  if (a.shape != b.shape) return false;
  if (a.shape == RelationShape::box) return a.box.size() == b.box.size() && a.box == b.box;
  return a.D.rows() == b.D.rows() && a.D.cols() == b.D.cols() && a.D == b.D;
}

double gauge_squared(const ErrorSet& set, const double* e) {
  if (set.shape == RelationShape::box) {
    double g = 0.0;
    for (Eigen::Index k = 0; k < set.box.size(); ++k) {
      const double t = e[k] / set.box(k);
      g = std::max(g, t * t);
    }
    return g;
  }
  // eᵀ D e, column by column (the order the verifier always used).
  const Eigen::Index n = set.D.rows();
  double s = 0.0;
  for (Eigen::Index c = 0; c < n; ++c) {
    double dc = 0.0;
    const double* col = set.D.data() + c * n;
    for (Eigen::Index r = 0; r < n; ++r) dc += col[r] * e[r];
    s += dc * e[c];
  }
  return s;
}

double gauge_squared(const ErrorSet& set, const Eigen::VectorXd& e) {
  ensure(e.size() == set.dim(), "gauge_squared: the error has the wrong dimension");
  if (set.shape == RelationShape::box) return gauge_squared(set, e.data());
  return e.dot(set.D * e);  // Eigen's order (the initial decision and R_r always used it)
}

bool within(const ErrorSet& set, double gauge2, double epsilon, double state_scale) {
  const double rounding = 1e-10 * (1.0 + state_scale);
  const double allowance = set.rounding_norm * rounding * rounding;
  return gauge2 <= epsilon * epsilon * (1.0 + 1e-12) + allowance;
}

double output_condition_ratio(const Eigen::MatrixXd& C, const Eigen::MatrixXd& D) {
  if (C.rows() == 0) return 0.0;
  const Eigen::LLT<Eigen::MatrixXd> cholesky(D);
  if (cholesky.info() != Eigen::Success) throw Error("similarity: D is not positive definite");
  // λ_max(C'C, D) = ‖L⁻¹ Cᵀ‖₂² with D = L Lᵀ.
  const Eigen::MatrixXd M = cholesky.matrixL().solve(C.transpose());
  const double sigma = Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()(0);
  return sigma * sigma;
}

double repair_output_condition(Eigen::MatrixXd& D, const Eigen::MatrixXd& C) {
  const double ratio = output_condition_ratio(C, D);
  if (!(ratio > 1.0)) return 1.0;
  const double factor = ratio * (1.0 + 1e-12);
  D *= factor;
  return factor;
}

double repair_box_output_condition(Eigen::VectorXd& box, const Eigen::MatrixXd& C) {
  const double ratio = output_condition_ratio(C, ErrorSet::box_set(box));
  if (ratio > 1.0) box /= ratio;
  return std::max(1.0, ratio);
}

WeightingDefect weighting_matrix_defect(const Eigen::MatrixXd& D, const Eigen::MatrixXd& C) {
  if ((D - D.transpose()).norm() > 1e-12 * D.norm()) return WeightingDefect::not_symmetric;
  if (Eigen::LLT<Eigen::MatrixXd>(D).info() != Eigen::Success) return WeightingDefect::not_positive_definite;
  if (!satisfies_output_condition(output_condition_ratio(C, D))) return WeightingDefect::violates_output_condition;
  return WeightingDefect::none;
}

const char* weighting_defect_text(WeightingDefect defect) {
  switch (defect) {
    case WeightingDefect::not_symmetric:
      return "is not symmetric";
    case WeightingDefect::not_positive_definite:
      return "is not positive definite";
    case WeightingDefect::violates_output_condition:
      return "violates CᵀC ⪯ D";
    case WeightingDefect::none:
      break;
  }
  return "";
}

double output_condition_ratio(const Eigen::MatrixXd& C, const ErrorSet& set) {
  if (set.shape == RelationShape::ellipsoid) return output_condition_ratio(C, set.D);
  ensure(C.cols() == set.box.size(), "output_condition_ratio: C and the box differ in dimension");
  if (C.rows() == 0) return 0.0;
  return (C.cwiseAbs() * set.box).maxCoeff();
}

OutputSet output_set(const ErrorSet& set, const Eigen::MatrixXd& C, double epsilon) {
  OutputSet o;
  if (set.shape == RelationShape::ellipsoid) {
    o.radius = epsilon;
    return o;
  }
  o.is_box = true;
  // Rounded up: a few ulps of the sum, so that the box holds C(εS).
  o.radii = (epsilon * (C.cwiseAbs() * set.box)).array() * (1.0 + 1e-14);
  return o;
}

OutputSet enlarged(const OutputSet& set, double radius) {
  OutputSet o = set;
  if (radius == 0.0) return o;
  if (o.is_box) o.radii = o.radii.array() + radius;
  else o.radius = set.radius + radius;
  return o;
}

OutputSet minkowski_sum(const OutputSet& a, const OutputSet& b) {
  if (!b.is_box) return enlarged(a, b.radius);
  if (!a.is_box) return enlarged(b, a.radius);
  ensure(a.radii.size() == b.radii.size(), "minkowski_sum: output sets of different dimension");
  OutputSet o;
  o.is_box = true;
  o.radii.resize(a.radii.size());
  for (Eigen::Index k = 0; k < a.radii.size(); ++k) o.radii(k) = (a.radii(k) + b.radii(k)) * (1.0 + 1e-15);  // rounded up
  return o;
}

double input_excursion(const ErrorSet& set, double epsilon, const Eigen::RowVectorXd& row) {
  if (set.shape == RelationShape::box) return epsilon * row.cwiseAbs().dot(set.box.transpose());
  const Eigen::MatrixXd D_inverse = set.D.ldlt().solve(Eigen::MatrixXd::Identity(set.D.rows(), set.D.cols()));
  return epsilon * std::sqrt(std::max(0.0, row.dot(D_inverse * row.transpose())));
}

Eigen::VectorXd bounding_half_widths(const ErrorSet& set, const Eigen::MatrixXd& frame, double epsilon) {
  ensure(frame.rows() == frame.cols() && frame.cols() == set.dim(), "bounding_half_widths: the frame and the set differ in dimension");
  if (set.shape == RelationShape::box) return (epsilon * (frame.cwiseAbs() * set.box)).array() * (1.0 + 1e-14);  // rounded up
  // The ellipsoid {eᵀ D_x e ≤ ε²} with D_x = R D Rᵀ (R orthogonal) has half-widths ε √diag(D_x⁻¹).
  const Eigen::MatrixXd D_state = frame * set.D * frame.transpose();
  const Eigen::MatrixXd D_inverse = D_state.ldlt().solve(Eigen::MatrixXd::Identity(D_state.rows(), D_state.cols()));
  return epsilon * D_inverse.diagonal().cwiseMax(0.0).cwiseSqrt();
}

}  // namespace mlsr
