// The /reduction group of a policy file. See reduction_file.hpp.
#include "common/files/reduction_file.hpp"

#include "common/spec/relation.hpp"

#include <cmath>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr {

void write_reduction_group(Hdf5Writer& w, const ReductionRecord& r) {
  const ReducedModel& m = r.model;
  const ReducedRelation& rel = r.relation;
  w.strings("/reduction/method", {m.method});
  w.matrix("/reduction/P", m.P);
  w.matrix("/reduction/P_pinv", m.P_pinv);
  w.vector("/reduction/c", m.c);
  w.matrix("/reduction/Q", m.Q);
  w.matrix("/reduction/K", rel.K);
  if (rel.set.shape == RelationShape::box) {  // an ellipsoid's file is as before (no /reduction/shape)
    w.strings("/reduction/shape", {relation_shape_name(rel.set.shape)});
    w.vector("/reduction/box", rel.set.box);
  } else {
    w.matrix("/reduction/D", rel.set.D);
  }
  w.scalar("/reduction/epsilon", rel.epsilon);
  w.scalar("/reduction/delta", rel.delta);
  w.scalar("/reduction/lambda", rel.lambda);
  w.scalar("/reduction/truncation_radius", rel.truncation_radius);
  w.matrix("/reduction/truncation_basis", rel.truncation_basis);
  w.vector("/reduction/disturbance_centre", rel.centre);
  w.matrix("/reduction/disturbance_generators", rel.generators);
  w.vector("/reduction/reduced_lower", rel.reduced_lower);
  w.vector("/reduction/reduced_upper", rel.reduced_upper);
  w.vector("/reduction/input_lower", rel.input_lower);
  w.vector("/reduction/input_upper", rel.input_upper);
  w.vector("/reduction/actuator_lower", r.input_lower);
  w.vector("/reduction/actuator_upper", r.input_upper);
  w.matrix("/reduction/grid_delta", r.grid_delta);
  w.scalar("/reduction/sdp_solves", static_cast<std::int64_t>(rel.sdp_solves));
  w.matrix("/reduction/full_model/A", m.A);
  w.matrix("/reduction/full_model/B", m.B);
  w.matrix("/reduction/full_model/C", m.C);
  w.matrix("/reduction/full_model/Bw", m.Bw);
  w.vector("/reduction/full_model/offset", m.a);
  w.matrix("/reduction/reduced_model/A", m.A_r);
  w.matrix("/reduction/reduced_model/B", m.B_r);
  w.matrix("/reduction/reduced_model/C", m.C_r);
  w.matrix("/reduction/reduced_model/Bw", m.Bw_r);
  w.matrix("/reduction/reduced_model/noise_factor", m.noise_factor);
  w.vector("/reduction/reduced_model/offset", m.a_r);
  w.vector("/reduction/reduced_model/output_offset", m.output_offset);
  w.matrix("/reduction/mismatch/state", m.state_mismatch);
  w.matrix("/reduction/mismatch/input", m.input_mismatch);
  w.vector("/reduction/mismatch/constant", m.constant_mismatch);
  w.matrix("/reduction/mismatch/noise", m.truncated_noise);
}

namespace {

class GroupReader {
 public:
  GroupReader(const Hdf5Reader& r, std::string path) : r_(r), path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& name, const std::string& message) const {
    throw Error(path_ + ": /reduction/" + name + " " + message + " (see docs/policy-format.md, /reduction)");
  }
  void require(const std::string& name) const {
    if (!r_.has("/reduction/" + name)) fail(name, "is missing; a policy file with a /reduction group needs it");
  }
  Eigen::MatrixXd matrix(const std::string& name, Eigen::Index rows, Eigen::Index cols) const {
    require(name);
    Eigen::MatrixXd m = r_.matrix("/reduction/" + name);
    if (m.rows() != rows || m.cols() != cols) {
      std::ostringstream s;
      s << "is " << m.rows() << "×" << m.cols() << "; expected " << rows << "×" << cols;
      fail(name, s.str());
    }
    if (!m.allFinite()) fail(name, "has non-finite entries; expected finite numbers");
    return m;
  }
  Eigen::MatrixXd matrix_any_cols(const std::string& name, Eigen::Index rows) const {
    require(name);
    std::vector<std::int64_t> shape;
    (void)r_.doubles("/reduction/" + name, &shape);
    if (shape.size() != 2) fail(name, "is not a matrix; expected " + std::to_string(rows) + "×k");
    return matrix(name, rows, static_cast<Eigen::Index>(shape[1]));
  }
  Eigen::VectorXd vector(const std::string& name, Eigen::Index size) const {
    require(name);
    Eigen::VectorXd v = r_.vector("/reduction/" + name);
    if (v.size() != size) fail(name, "has " + std::to_string(v.size()) + " entries; expected " + std::to_string(size));
    if (!v.allFinite()) fail(name, "has non-finite entries; expected finite numbers");
    return v;
  }
  double scalar(const std::string& name) const {
    require(name);
    const double v = r_.scalar("/reduction/" + name);
    if (!std::isfinite(v)) fail(name, "is not finite");
    return v;
  }

 private:
  const Hdf5Reader& r_;
  std::string path_;
};

}  // namespace

ReductionRecord read_reduction_group(const Hdf5Reader& reader, const std::string& path, Eigen::Index r,
                                     Eigen::Index mdim, Eigen::Index q, Eigen::Index L) {
  const GroupReader g(reader, path);
  ReductionRecord rec;
  ReducedModel& m = rec.model;
  ReducedRelation& rel = rec.relation;
  g.require("P");
  const Eigen::MatrixXd P_raw = reader.matrix("/reduction/P");
  const Eigen::Index n = P_raw.rows();
  if (P_raw.cols() != r || n <= r)
    g.fail("P", "is " + std::to_string(P_raw.rows()) + "×" + std::to_string(P_raw.cols()) + "; expected n×" +
                    std::to_string(r) + " with n > " + std::to_string(r) + " (r = dimension of /model/A)");
  m.P = g.matrix("P", n, r);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m.P);
  if (!(svd.singularValues()(r - 1) > 1e-10 * svd.singularValues()(0)))
    g.fail("P", "does not have full column rank; expected r linearly independent columns");
  m.P_pinv = g.matrix("P_pinv", r, n);
  const Eigen::MatrixXd pinv = (m.P.transpose() * m.P).ldlt().solve(m.P.transpose());
  if ((pinv - m.P_pinv).norm() > 1e-8 * std::max(1.0, pinv.norm()))
    g.fail("P_pinv", "is not (PᵀP)⁻¹Pᵀ of /reduction/P; expected the pseudo-inverse of P");
  m.c = g.vector("c", n);
  m.Q = g.matrix("Q", mdim, r);
  m.A = g.matrix("full_model/A", n, n);
  m.B = g.matrix("full_model/B", n, mdim);
  g.require("full_model/C");
  const Eigen::MatrixXd C_raw = reader.matrix("/reduction/full_model/C");
  if (C_raw.rows() != q) g.fail("full_model/C", "has " + std::to_string(C_raw.rows()) + " rows; expected " + std::to_string(q) + " (rows of /model/C)");
  m.C = g.matrix("full_model/C", q, n);
  g.require("full_model/Bw");
  const Eigen::Index p = reader.matrix("/reduction/full_model/Bw").cols();
  m.Bw = g.matrix("full_model/Bw", n, p);
  m.a = g.vector("full_model/offset", n);
  m.A_r = g.matrix("reduced_model/A", r, r);
  m.B_r = g.matrix("reduced_model/B", r, mdim);
  m.C_r = g.matrix("reduced_model/C", q, r);
  m.Bw_r = g.matrix("reduced_model/Bw", r, p);
  m.noise_factor = g.matrix("reduced_model/noise_factor", r, r);
  if (Eigen::FullPivLU<Eigen::MatrixXd>(m.noise_factor).rank() < r)
    g.fail("reduced_model/noise_factor", "is singular; expected the regular factor S_r of the reduced noise covariance");
  m.a_r = g.vector("reduced_model/offset", r);
  m.output_offset = g.vector("reduced_model/output_offset", q);
  m.state_mismatch = g.matrix("mismatch/state", n, r);
  m.input_mismatch = g.matrix("mismatch/input", n, mdim);
  m.constant_mismatch = g.vector("mismatch/constant", n);
  m.truncated_noise = g.matrix("mismatch/noise", n, p);
  {
    g.require("method");
    const auto method = reader.strings("/reduction/method");
    m.method = method.empty() ? "" : method[0];
  }
  rel.K = g.matrix("K", mdim, n);
  bool is_box = false;
  if (reader.has("/reduction/shape")) {  // absent in files written before box relations: an ellipsoid
    const auto names = reader.strings("/reduction/shape");
    const auto shape = parse_relation_shape(names.empty() ? std::string() : names[0]);
    if (!shape) g.fail("shape", "is not \"ellipsoid\" or \"box\"");
    is_box = *shape == RelationShape::box;
  }
  if (is_box) {
    const Eigen::VectorXd w_r = g.vector("box", n);
    if (!(w_r.array() > 0.0).all()) g.fail("box", "has a half-width ≤ 0; expected w_r > 0");
    rel.set = ErrorSet::box_set(w_r);
    const double ratio = output_condition_ratio(m.C, rel.set);
    if (!satisfies_output_condition(ratio))
      g.fail("box", "violates Σ_l |C_kl| w_l ≤ 1 (ratio " + std::to_string(ratio) + "); expected ≤ 1");
  } else {
    const Eigen::MatrixXd D_r = g.matrix("D", n, n);
    const WeightingDefect defect = weighting_matrix_defect(D_r, m.C);
    if (defect == WeightingDefect::not_symmetric || defect == WeightingDefect::not_positive_definite)
      g.fail("D", "is not symmetric positive definite; expected D_r ≻ 0 with CᵀC ⪯ D_r");
    const double ratio = output_condition_ratio(m.C, D_r);
    if (!satisfies_output_condition(ratio)) g.fail("D", "violates CᵀC ⪯ D_r (ratio " + std::to_string(ratio) + "); expected ≤ 1");
    rel.set = ErrorSet::ellipsoid(D_r);
  }
  rel.epsilon = g.scalar("epsilon");
  if (rel.epsilon < 0.0) g.fail("epsilon", "is negative; expected ε_r ≥ 0");
  rel.delta = g.scalar("delta");
  if (!(rel.delta >= 0.0 && rel.delta <= 1.0)) g.fail("delta", "is outside [0, 1]; expected a probability δ_r");
  rel.lambda = g.scalar("lambda");
  rel.truncation_radius = g.scalar("truncation_radius");
  rel.truncation_basis = g.matrix_any_cols("truncation_basis", n);
  rel.centre = g.vector("disturbance_centre", n);
  rel.generators = g.matrix_any_cols("disturbance_generators", n);
  rel.reduced_lower = g.vector("reduced_lower", r);
  rel.reduced_upper = g.vector("reduced_upper", r);
  rel.input_lower = g.vector("input_lower", mdim);
  rel.input_upper = g.vector("input_upper", mdim);
  rec.input_lower = g.vector("actuator_lower", mdim);
  rec.input_upper = g.vector("actuator_upper", mdim);
  if (!((rec.input_lower.array() <= rec.input_upper.array()).all()))
    g.fail("actuator_lower", "is above /reduction/actuator_upper; expected the input box U");
  rec.grid_delta = g.matrix("grid_delta", L, L);
  if ((rec.grid_delta.array() < 0.0).any() || (rec.grid_delta.array() > 1.0).any())
    g.fail("grid_delta", "has an entry outside [0, 1]; expected the grid layers' δ_ij");
  rel.sdp_solves = static_cast<int>(reader.has("/reduction/sdp_solves") ? reader.integer("/reduction/sdp_solves") : 0);
  return rec;
}

}  // namespace mlsr
