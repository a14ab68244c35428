// quantify_reduced_box and check_reduced_box. See reduced_relation_box.hpp and docs/reduction.md.
#include "synth/relation/reduced_relation_box.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "common/core/error.hpp"
#include "common/core/rounding_slack.hpp"
#include "synth/lmi/margin_ladder.hpp"
#include "synth/lmi/sdp_solver.hpp"
#include "synth/relation/box_rows.hpp"

namespace mlsr {
namespace {

// Objective t + weight · Σ W: a small box also in unobserved directions, and a bounded LP
// (no upper bound on W: a large constant would loosen the solver's relative tolerance).
constexpr double width_weight = 1e-6;
// W_k ≥ 10⁻⁴ max h: where a gain cancels a row exactly the LP would otherwise shrink that width to
// rounding level, and the membership rule's rounding allowance (relative to the smallest width,
// common/spec/relation.hpp) would then loosen the other widths by up to w_k / w_min.
constexpr double width_floor = 1e-4;
constexpr double sample_tolerance = 1e-9;     // relative, of the sampled images
constexpr int max_vertex_dim = 12;

std::string text(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

Eigen::MatrixXd scalar(double v) { return Eigen::MatrixXd::Constant(1, 1, v); }

// h_k = max over the zonotope of |d_k| = |centre_k| + Σ_g |G_kg| (all generators), rounded up.
Eigen::VectorXd row_support(const DisturbanceZonotope& z) {
  Eigen::VectorXd h = z.centre.cwiseAbs();
  if (z.kept.cols() > 0) h += z.kept.cwiseAbs().rowwise().sum();
  if (z.dropped.cols() > 0) h += z.dropped.cwiseAbs().rowwise().sum();
  const double count = static_cast<double>(z.kept.cols() + z.dropped.cols() + 2);
  return h * (1.0 + 2.0 * count * unit_roundoff);
}

struct BoxLpLayout {
  int n = 0, m = 0, q = 0;
  int w(int l) const { return l; }
  int v(int a, int l) const { return n + a * n + l; }
  int t(int k, int l) const { return n + m * n + k * n + l; }
  int u(int a, int l) const { return n + m * n + n * n + a * n + l; }
  int radius() const { return n + 2 * m * n + n * n; }
  int count() const { return radius() + 1; }
};

void add_scalar(SdpProblem& lp, double constant, std::vector<std::pair<int, double>> terms) {
  LmiBlock b;
  b.constant = scalar(constant);
  for (const auto& [index, coefficient] : terms)
    if (coefficient != 0.0) b.terms.emplace_back(index, scalar(coefficient));
  lp.blocks.push_back(std::move(b));
}

// The LP of the header in units of max h (h_unit = h / scale, limit = k_a / scale).
SdpProblem box_lp(const ReducedModel& md, const Eigen::VectorXd& h_unit, const Eigen::VectorXd& limit, double mu,
                  BoxLpLayout& at) {
  const int n = static_cast<int>(md.A.rows()), m = static_cast<int>(md.B.cols()), q = static_cast<int>(md.C.rows());
  at = {n, m, q};
  SdpProblem lp;
  lp.num_variables = at.count();
  lp.objective = Eigen::VectorXd::Zero(lp.num_variables);
  lp.objective(at.radius()) = 1.0;
  for (int l = 0; l < n; ++l) lp.objective(at.w(l)) = width_weight;
  for (int k = 0; k < n; ++k) {
    for (int l = 0; l < n; ++l)
      for (const double sign : {1.0, -1.0}) {  // T_kl − sign (A_kl W_l + Σ_a B_ka V_al) ≥ 0
        std::vector<std::pair<int, double>> terms{{at.t(k, l), 1.0}, {at.w(l), -sign * md.A(k, l)}};
        for (int a = 0; a < m; ++a) terms.emplace_back(at.v(a, l), -sign * md.B(k, a));
        add_scalar(lp, 0.0, terms);
      }
    std::vector<std::pair<int, double>> row{{at.w(k), 1.0}};  // W_k − Σ_l T_kl − h_k − μ ≥ 0
    for (int l = 0; l < n; ++l) row.emplace_back(at.t(k, l), -1.0);
    add_scalar(lp, -h_unit(k) - mu, row);
    add_scalar(lp, -std::max(mu, width_floor), {{at.w(k), 1.0}});  // W_k ≥ 10⁻⁴ max h
  }
  for (int o = 0; o < q; ++o) {  // t − Σ_l |C_ol| W_l ≥ 0
    std::vector<std::pair<int, double>> terms{{at.radius(), 1.0}};
    for (int l = 0; l < n; ++l) terms.emplace_back(at.w(l), -std::abs(md.C(o, l)));
    add_scalar(lp, 0.0, terms);
  }
  for (int a = 0; a < m; ++a) {
    for (int l = 0; l < n; ++l)
      for (const double sign : {1.0, -1.0}) add_scalar(lp, 0.0, {{at.u(a, l), 1.0}, {at.v(a, l), -sign}});
    std::vector<std::pair<int, double>> sum;  // k_a − μ − Σ_l U_al ≥ 0 (the excursion Σ_l |K_al| W_l)
    for (int l = 0; l < n; ++l) sum.emplace_back(at.u(a, l), -1.0);
    if (std::isfinite(limit(a))) add_scalar(lp, limit(a) - mu, sum);
  }
  return lp;
}

// From the LP point to (w, K, ε_r); then the re-check.
bool certify_box(const ReducedModel& md, const SdpSolution& solution, const BoxLpLayout& at, double scale,
                 ReducedRelation& rel, std::string& failure) {
  const Eigen::Index n = at.n, m = at.m;
  Eigen::VectorXd W(n);
  Eigen::MatrixXd K(m, n);
  for (int l = 0; l < n; ++l) W(l) = solution.y(at.w(l));
  if (!W.allFinite() || !(W.array() > 0.0).all()) {
    failure = "the LP returned a box with a non-positive width";
    return false;
  }
  for (int a = 0; a < m; ++a)
    for (int l = 0; l < n; ++l) K(a, l) = solution.y(at.v(a, l)) / W(l);
  W *= scale;
  const double radius = (md.C.cwiseAbs() * W).maxCoeff();
  if (!(radius > 0.0) || !std::isfinite(radius)) {
    failure = "the box has no output radius";
    return false;
  }
  ReducedRelation trial = rel;
  Eigen::VectorXd w = W / radius;
  const double factor = repair_box_output_condition(w, md.C);
  trial.set = ErrorSet::box_set(w);
  trial.epsilon = radius * factor * (1.0 + 1e-9);  // ε_r w ⊇ W: a larger box stays invariant
  trial.K = K;
  trial.lambda = 0.0;
  const ReducedRelationCheck check = check_reduced_box(md, trial);
  if (!check.passed) {
    failure = check.reason;
    return false;
  }
  rel = trial;
  return true;
}

}  // namespace

ReducedRelation quantify_reduced_box(const ReducedModel& md, const Box& reduced_box, const Box& input_box,
                                     double truncation_budget, const ReducedRelationOptions& options) {
  const std::string where = options.source + ": [reduction] shape = \"box\"";
  const Eigen::Index n = md.A.rows(), m = md.B.cols();
  ReducedRelation rel;
  rel.reduced_lower = reduced_box.lower;
  rel.reduced_upper = reduced_box.upper;
  rel.input_lower = input_box.lower;
  rel.input_upper = input_box.upper;
  {
    const DisturbanceZonotope probe = disturbance_zonotope(md, reduced_box, input_box, 1.0);
    rel.truncation_radius = truncation_radius_for(truncation_budget, probe.truncated_rank);
    rel.delta = truncation_probability(rel.truncation_radius, probe.truncated_rank);
  }
  const DisturbanceZonotope z = disturbance_zonotope(md, reduced_box, input_box, rel.truncation_radius);
  rel.truncation_basis = z.truncation_basis;
  rel.centre = z.centre;
  rel.generators = Eigen::MatrixXd(n, z.kept.cols() + z.dropped.cols());
  rel.generators << z.kept, z.dropped;  // the box's support uses every generator
  const Eigen::VectorXd h = row_support(z);
  const double scale = h.maxCoeff();
  if (!(scale > 0.0)) {  // the exact case: d ≡ 0, R_r = {e = 0}
    rel.K = Eigen::MatrixXd::Zero(m, n);
    const Eigen::VectorXd ones = Eigen::VectorXd::Ones(n);
    rel.set = ErrorSet::box_set(ones / std::max(output_condition_ratio(md.C, ErrorSet::box_set(ones)), 1e-300));
    rel.epsilon = 0.0;
    const ReducedRelationCheck check = check_reduced_box(md, rel);
    ensure(check.passed, "the exact box reduction failed its own check: " + check.reason);
    return rel;
  }
  const Eigen::VectorXd limit =
      (options.interface_share > 0.0 ? options.interface_share : std::numeric_limits<double>::infinity()) * 0.5 *
      (input_box.upper - input_box.lower) / scale;
  std::string failure = "no LP point";
  for (const double mu : margin_ladder) {
    BoxLpLayout at;
    const SdpSolution solution = solve_sdp(box_lp(md, h / scale, limit, mu, at));
    ++rel.sdp_solves;
    if (solution.status == SdpStatus::infeasible) {
      failure = "the LP is infeasible";
      break;
    }
    if (solution.status != SdpStatus::solved && solution.status != SdpStatus::inaccurate) {
      failure = "the LP solver returned no point (" + to_string(solution.status) + ")";
      continue;
    }
    if (certify_box(md, solution, at, scale, rel, failure)) return rel;
  }
  throw Error(where + ": no box of the error e = x − P x_r − c is invariant under its disturbance set (" + failure +
              "); what would work: a projection P closer to an invariant subspace of A (AP ≈ PA_r), a smaller "
              "[state_space] box of x_r, a larger reduction.truncation budget, a larger reduction.interface_share, "
              "or shape = \"ellipsoid\"");
}

ReducedRelationCheck check_reduced_box(const ReducedModel& md, const ReducedRelation& rel, int samples) {
  ReducedRelationCheck check;
  auto fail = [&check](std::string reason) {
    check.passed = false;
    check.reason = std::move(reason);
    return check;
  };
  const Eigen::Index n = md.A.rows(), m = md.B.cols();
  const Eigen::VectorXd& w = rel.set.box;
  if (w.size() != n || rel.K.rows() != m || rel.K.cols() != n) return fail("sizes of w_r or K_r do not match the model");
  if (!w.allFinite() || !(w.array() > 0.0).all() || !rel.K.allFinite() || !std::isfinite(rel.epsilon) ||
      rel.epsilon < 0.0)
    return fail("non-finite or non-positive w_r, non-finite K_r or ε_r");
  if (!satisfies_output_condition(output_condition_ratio(md.C, rel.set)))
    return fail("w_r violates Σ_l |C_kl| w_l ≤ 1");
  const DisturbanceZonotope z = disturbance_zonotope(md, Box{rel.reduced_lower, rel.reduced_upper},
                                                     Box{rel.input_lower, rel.input_upper}, rel.truncation_radius);
  if (rel.delta < truncation_probability(rel.truncation_radius, z.truncated_rank))
    return fail("δ_r = " + text(rel.delta) + " is below the truncation probability of its radius");
  const Eigen::VectorXd h = row_support(z);
  const Eigen::VectorXd W = rel.epsilon * w;
  check.core_epsilon = rel.epsilon;
  if (rel.epsilon == 0.0) {
    if (h.maxCoeff() > 0.0) return fail("ε_r = 0 but the disturbance set is not {0}");
    check.passed = true;
    return check;
  }
  // The rows: Σ_l |M_kl| W_l + h_k ≤ W_k, with |M_exact| ≤ |fl(M)| + γ(|A| + |B||K|) and the sums
  // rounded up (box_rows.hpp).
  const Eigen::MatrixXd M = md.A + md.B * rel.K;
  const Eigen::VectorXd lhs =
      box_row_sums(M, md.A.cwiseAbs() + md.B.cwiseAbs() * rel.K.cwiseAbs(), m, 1.0, W, h);
  for (Eigen::Index k = 0; k < n; ++k) {
    check.worst_ratio = std::max(check.worst_ratio, lhs(k) / W(k));
    if (!(lhs(k) <= W(k)))
      return fail("row " + std::to_string(k + 1) + " of the box leaves it: Σ_l |M_kl| ε_r w_l + h_k = " + text(lhs(k)) +
                  " > ε_r w_k = " + text(W(k)));
  }
  // Sampled: vertices and random points e of the box, zonotope points d (per-row extremes, random vertices).
  std::mt19937_64 generator(20261222);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd G(n, z.kept.cols() + z.dropped.cols());
  G << z.kept, z.dropped;
  std::vector<Eigen::VectorXd> disturbances;
  for (Eigen::Index k = 0; k < n; ++k)
    for (const double sign : {1.0, -1.0})
      disturbances.push_back(z.centre + G * (sign * G.row(k).transpose().array().sign()).matrix());
  for (int s = 0; s < 16; ++s) {
    Eigen::VectorXd signs(G.cols());
    for (Eigen::Index g = 0; g < G.cols(); ++g) signs(g) = uniform(generator) < 0.0 ? -1.0 : 1.0;
    disturbances.push_back(z.centre + G * signs);
  }
  const long vertices = n <= max_vertex_dim ? (1L << n) : 0;
  for (long s = 0; s < vertices + samples; ++s) {
    Eigen::VectorXd e(n);
    for (Eigen::Index k = 0; k < n; ++k) e(k) = W(k) * (s < vertices ? (((s >> k) & 1L) ? -1.0 : 1.0) : uniform(generator));
    const Eigen::VectorXd image = M * e;
    for (const Eigen::VectorXd& d : disturbances)
      check.worst_ratio = std::max(check.worst_ratio, ((image + d).array().abs() / W.array()).maxCoeff());
  }
  if (check.worst_ratio > 1.0 + sample_tolerance)
    return fail("invariance violated on a sampled point: max_k |e⁺_k| / (ε_r w_k) = " + text(check.worst_ratio));
  check.passed = true;
  return check;
}

}  // namespace mlsr
