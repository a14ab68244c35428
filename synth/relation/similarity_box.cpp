// Box relations: box_widths, the pair SDP, its exact re-check (similarity_box.hpp).
//
// The SDP is written in normalised variables so that one margin μ means the same for every
// problem: F̃ = F·diag(ε_i w) (then F e = F̃ s for the vertex e = ε_i s∘w, s ∈ {±1}ⁿ) and
// T̃_kl ≥ |M_kl| ε_i w_l / (ε_j w_k), the share of entry (k, l) in row k's budget:
//   T̃_kl ∓ (A_kl ε_i w_l + (Bw F̃)_kl) / (ε_j w_k) ≥ 0,
//   1 − g_k / (2 ε_j w_k) − Σ_l T̃_kl ≥ μ,
//   [[r I_p, F̃ s], [(F̃ s)ᵀ, r]] ⪰ 0 for one s of each pair ±s      (or ‖F̃_{:,l}‖ ≤ σ_l, Σ σ_l ≤ r).
#include "synth/relation/similarity_box.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/core/error.hpp"
#include "common/core/rounding_slack.hpp"
#include "synth/lmi/margin_ladder.hpp"
#include "synth/lmi/sdp_solver.hpp"
#include "synth/relation/box_rows.hpp"

namespace mlsr {

namespace {


std::string text(double value) {
  std::ostringstream out;
  out.precision(6);
  out << value;
  return out.str();
}

Eigen::MatrixXd scalar_block(double value) { return Eigen::MatrixXd::Constant(1, 1, value); }

// The signs s of the vertices, one of each pair ±s (s_0 = +1), as columns.
Eigen::MatrixXd vertex_signs(Eigen::Index n) {
  const std::int64_t count = std::int64_t{1} << (n - 1);
  Eigen::MatrixXd s(n, count);
  for (std::int64_t v = 0; v < count; ++v) {
    s(0, v) = 1.0;
    for (Eigen::Index d = 1; d < n; ++d) s(d, v) = ((v >> (d - 1)) & 1) ? -1.0 : 1.0;
  }
  return s;
}

// max over the vertices e of ε·box(w) of ‖F e‖, or the column bound above
// max_box_vertex_dim, with the rounding of the sums bounded (rounded up).
double box_input_bound(const Eigen::MatrixXd& F, const Eigen::VectorXd& w, double epsilon) {
  const Eigen::Index n = w.size(), p = F.rows();
  const double rounding = 1.0 + 4.0 * static_cast<double>(n + p + 4) * unit_roundoff;
  const Eigen::MatrixXd scaled = F * (epsilon * w).asDiagonal();
  double worst = 0.0;
  if (n <= max_box_vertex_dim) {
    const Eigen::MatrixXd signs = vertex_signs(n);
    for (Eigen::Index v = 0; v < signs.cols(); ++v) worst = std::max(worst, (scaled * signs.col(v)).norm());
  } else {
    for (Eigen::Index l = 0; l < n; ++l) worst += scaled.col(l).norm();
  }
  return worst * rounding;
}

struct BoxSdpLayout {
  int p = 0, n = 0, sigma = 0;  // sigma: the column bound's variables (0 with vertices)
  int m = 0;                    // interface gain rows (0 without feedback = optimised)
  int f(int a, int l) const { return a * n + l; }
  int t(int k, int l) const { return p * n + k * n + l; }
  int s(int l) const { return p * n + n * n + l; }
  int r() const { return p * n + n * n + sigma; }
  int k(int a, int l) const { return r() + 1 + a * n + l; }          // K̃ = K diag(ε_i w)
  int u(int a, int l) const { return r() + 1 + m * n + a * n + l; }  // |K̃_al| ≤ u_al
  int count() const { return r() + 1 + 2 * m * n; }
};

// With feedback = optimised: |K̃_al| ≤ u_al and Σ_l u_al ≤ margin_a (1 − μ) per input axis.
void add_excursion_blocks(SdpProblem& sdp, const BoxSdpLayout& at, const Eigen::VectorXd& margin, double mu) {
  for (int a = 0; a < at.m; ++a) {
    for (int l = 0; l < at.n; ++l)
      for (const double sign : {1.0, -1.0}) {  // u_al − sign·K̃_al ≥ 0
        LmiBlock b;
        b.constant = scalar_block(0.0);
        b.terms.emplace_back(at.u(a, l), scalar_block(1.0));
        b.terms.emplace_back(at.k(a, l), scalar_block(-sign));
        sdp.blocks.push_back(std::move(b));
      }
    LmiBlock sum;  // 1 − μ − Σ_l u_al / margin_a ≥ 0
    sum.constant = scalar_block(1.0 - mu);
    for (int l = 0; l < at.n; ++l) sum.terms.emplace_back(at.u(a, l), scalar_block(-1.0 / margin(a)));
    sdp.blocks.push_back(std::move(sum));
  }
}

// The input-bound blocks: per vertex pair, or per column with Σ σ_l ≤ r.
void add_input_blocks(SdpProblem& sdp, const BoxSdpLayout& at) {
  const int p = at.p, n = at.n;
  auto soc_block = [&](int radius_variable, auto&& coefficient_of) {
    LmiBlock b;
    b.constant = Eigen::MatrixXd::Zero(p + 1, p + 1);
    b.terms.emplace_back(radius_variable, Eigen::MatrixXd::Identity(p + 1, p + 1));
    for (int a = 0; a < p; ++a)
      for (int l = 0; l < n; ++l) {
        const double c = coefficient_of(l);
        if (c == 0.0) continue;
        Eigen::MatrixXd m = Eigen::MatrixXd::Zero(p + 1, p + 1);
        m(a, p) = m(p, a) = c;
        b.terms.emplace_back(at.f(a, l), m);
      }
    sdp.blocks.push_back(std::move(b));
  };
  if (at.sigma == 0) {
    const Eigen::MatrixXd signs = vertex_signs(n);
    for (Eigen::Index v = 0; v < signs.cols(); ++v) soc_block(at.r(), [&](int l) { return signs(l, v); });
    return;
  }
  for (int column = 0; column < n; ++column)
    soc_block(at.s(column), [&](int l) { return l == column ? 1.0 : 0.0; });
  LmiBlock sum;  // r − Σ σ_l ≥ 0
  sum.constant = scalar_block(0.0);
  sum.terms.emplace_back(at.r(), scalar_block(1.0));
  for (int l = 0; l < n; ++l) sum.terms.emplace_back(at.s(l), scalar_block(-1.0));
  sdp.blocks.push_back(std::move(sum));
}

SdpProblem box_pair_sdp(const SimilarityInput& sys, const Eigen::VectorXd& w, double eps_i, double eps_j,
                        double margin, BoxSdpLayout& at) {
  const int n = static_cast<int>(sys.A.rows()), p = static_cast<int>(sys.Bw.cols());
  const int m = sys.feedback == FeedbackMode::optimised ? static_cast<int>(sys.B.cols()) : 0;
  at = {p, n, n > max_box_vertex_dim ? n : 0, m};
  SdpProblem sdp;
  sdp.num_variables = at.count();
  sdp.objective = Eigen::VectorXd::Zero(sdp.num_variables);
  sdp.objective(at.r()) = 1.0;
  for (int k = 0; k < n; ++k) {
    const double budget = eps_j * w(k);
    for (int l = 0; l < n; ++l)
      for (const double sign : {1.0, -1.0}) {  // T̃_kl − sign·(share of M_kl) ≥ 0
        LmiBlock b;
        b.constant = scalar_block(-sign * sys.A(k, l) * eps_i * w(l) / budget);
        b.terms.emplace_back(at.t(k, l), scalar_block(1.0));
        for (int a = 0; a < p; ++a)
          if (sys.Bw(k, a) != 0.0) b.terms.emplace_back(at.f(a, l), scalar_block(-sign * sys.Bw(k, a) / budget));
        for (int a = 0; a < m; ++a)  // M = A + B K + Bw F
          if (sys.B(k, a) != 0.0) b.terms.emplace_back(at.k(a, l), scalar_block(-sign * sys.B(k, a) / budget));
        sdp.blocks.push_back(std::move(b));
      }
    LmiBlock row;  // 1 − g_k/(2 ε_j w_k) − μ − Σ_l T̃_kl ≥ 0
    row.constant = scalar_block(1.0 - sys.cell_widths(k) / (2.0 * budget) - margin);
    for (int l = 0; l < n; ++l) row.terms.emplace_back(at.t(k, l), scalar_block(-1.0));
    sdp.blocks.push_back(std::move(row));
  }
  add_input_blocks(sdp, at);
  if (m > 0) add_excursion_blocks(sdp, at, sys.margin, margin);
  return sdp;
}

PairSimilarity certified_pair(const SimilarityInput& sys, const Eigen::VectorXd& w, double eps_i, double eps_j,
                              const Eigen::MatrixXd& F, const Eigen::MatrixXd& K) {
  PairSimilarity pair;
  const double bound = box_input_bound(F, w, eps_i);
  const double r = bound == 0.0 ? 0.0 : backed_off_radius(bound);
  const BoxPairCheck check = check_box_pair(sys, w, eps_i, eps_j, F, r, K);
  if (!check.passed) {
    pair.failure = check.reason;
    return pair;
  }
  pair.feasible = true;
  pair.r = r;
  pair.delta = delta_from_r(r);
  pair.F = F;
  pair.K = K;
  return pair;
}

}  // namespace

Eigen::VectorXd box_widths(const SimilarityInput& in) {
  const Eigen::Index n = in.A.rows();
  if (in.box) {
    if (in.box->size() != n || !in.box->allFinite() || !(in.box->array() > 0.0).all())
      throw Error("similarity: the box needs " + std::to_string(n) + " finite half-widths > 0 (one per state dimension)");
    // The parser checks this too, except with a reduction, whose C_r it does not know yet.
    const double ratio = output_condition_ratio(in.C, ErrorSet::box_set(*in.box));
    if (!satisfies_output_condition(ratio)) {
      std::ostringstream s;
      s << "similarity: key 'similarity.box' violates Σ_l |C_kl| w_l ≤ 1 on the grid's output matrix (the largest row "
           "sum is " << ratio << "); expected a box with ‖C e‖_∞ ≤ 1 on it, e.g. this box divided by " << ratio;
      throw Error(s.str());
    }
    return *in.box;
  }
  const Eigen::VectorXd half = in.cell_widths / 2.0;
  const Eigen::MatrixXd absolute = in.A.cwiseAbs();
  Eigen::VectorXd w;
  const double rho = absolute.eigenvalues().cwiseAbs().maxCoeff();
  if (rho < 1.0 - 1e-9) w = (Eigen::MatrixXd::Identity(n, n) - absolute).partialPivLu().solve(half);
  if (w.size() != n || !w.allFinite() || !(w.array() > 0.0).all()) w = half;  // ρ(|A|) ≥ 1: the deviation box
  if (!w.allFinite() || !(w.array() > 0.0).all())
    throw Error("similarity: no default box: a cell width is 0; give [similarity] box = [w_1, …, w_n] with w_k > 0");
  const double scale = output_condition_ratio(in.C, ErrorSet::box_set(w));
  if (scale > 0.0) w /= scale;
  return w;
}

BoxPairCheck check_box_pair(const SimilarityInput& sys, const Eigen::VectorXd& w, double eps_i, double eps_j,
                            const Eigen::MatrixXd& F, double r, const Eigen::MatrixXd& K) {
  BoxPairCheck check;
  const Eigen::Index n = sys.A.rows(), p = sys.Bw.cols();
  if (F.rows() != p || F.cols() != n || !F.allFinite()) {
    check.reason = "F has the wrong shape or non-finite entries";
    return check;
  }
  const bool gain = K.size() > 0;
  if (gain && (K.rows() != sys.B.cols() || K.cols() != n || sys.B.rows() != n || !K.allFinite() ||
               sys.margin.size() != K.rows())) {
    check.reason = "K, B or the margin have the wrong shape, or K non-finite entries";
    return check;
  }
  // |M_exact| ≤ |fl(A + B K + Bw F)| + γ (|A| + |B| |K| + |Bw| |F|) elementwise (box_rows.hpp).
  const Eigen::Index m = gain ? K.rows() : 0;
  Eigen::MatrixXd M = sys.A + sys.Bw * F;
  Eigen::MatrixXd size = sys.A.cwiseAbs() + sys.Bw.cwiseAbs() * F.cwiseAbs();
  if (gain) {
    M += sys.B * K;
    size += sys.B.cwiseAbs() * K.cwiseAbs();
  }
  const Eigen::VectorXd lhs = box_row_sums(M, size, m + p, eps_i, w, sys.cell_widths / 2.0);
  const double sum_rounding = box_sum_rounding(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const double ratio = lhs(k) / (eps_j * w(k));
    check.worst_row_ratio = std::max(check.worst_row_ratio, ratio);
    if (!(ratio <= 1.0) && check.reason.empty())
      check.reason = "row " + std::to_string(k + 1) + " of the box leaves ε_j w: Σ_l |M_kl| ε_i w_l + g_k/2 = " +
                     text(lhs(k)) + " > ε_j w_k = " + text(eps_j * w(k));
  }
  // The input excursion max_{e ∈ ε_i S} |(K e)_a| = ε_i Σ_l |K_al| w_l ≤ margin_a (rounded up).
  for (Eigen::Index a = 0; a < m && check.reason.empty(); ++a) {
    const double excursion = input_excursion(ErrorSet::box_set(w), eps_i, K.row(a)) * sum_rounding;
    if (!(excursion <= sys.margin(a)))
      check.reason = "the interface's excursion on input " + std::to_string(a + 1) + " is " + text(excursion) +
                     " > margin " + text(sys.margin(a));
  }
  check.input_bound = box_input_bound(F, w, eps_i);
  if (!(check.input_bound <= r) && check.reason.empty())
    check.reason = "‖F e‖ reaches " + text(check.input_bound) + " > r = " + text(r) + " on a vertex of the box";
  check.passed = check.reason.empty();
  return check;
}

PairSimilarity quantify_box_pair(const SimilarityInput& sys, const Eigen::VectorXd& w, double eps_i, double eps_j) {
  const Eigen::Index n = sys.A.rows(), p = sys.Bw.cols();
  PairSimilarity pair;
  pair.F = Eigen::MatrixXd::Zero(p, n);
  for (Eigen::Index k = 0; k < n; ++k)
    if (!(sys.cell_widths(k) / 2.0 < eps_j * w(k))) {
      pair.failure = "the deviation g_" + std::to_string(k + 1) + "/2 = " + text(sys.cell_widths(k) / 2.0) +
                     " alone is not below ε_j w_" + std::to_string(k + 1) + " = " + text(eps_j * w(k));
      return pair;
    }
  const bool optimised = sys.feedback == FeedbackMode::optimised;
  const Eigen::MatrixXd no_gain = optimised ? Eigen::MatrixXd::Zero(sys.B.cols(), n) : Eigen::MatrixXd();
  // F = 0 (and K = 0) first: δ = 0 when A alone keeps the box.
  PairSimilarity zero = certified_pair(sys, w, eps_i, eps_j, Eigen::MatrixXd::Zero(p, n), no_gain);
  if (zero.feasible) return zero;
  std::string failure = zero.failure;
  int solves = 0;
  for (const double margin : margin_ladder) {
    BoxSdpLayout at;
    const SdpSolution solution = solve_sdp(box_pair_sdp(sys, w, eps_i, eps_j, margin, at));
    ++solves;
    if (solution.status == SdpStatus::infeasible) {
      failure = "the SDP is infeasible (no F keeps the box)";
      break;
    }
    if (solution.status == SdpStatus::failed || solution.status == SdpStatus::unbounded) {
      failure = "the SDP solver returned no point (" + to_string(solution.status) + ")";
      continue;
    }
    Eigen::MatrixXd F(p, n), K = no_gain;
    for (int a = 0; a < p; ++a)
      for (int l = 0; l < n; ++l) F(a, l) = solution.y(at.f(a, l)) / (eps_i * w(l));
    for (int a = 0; a < at.m; ++a)
      for (int l = 0; l < n; ++l) K(a, l) = solution.y(at.k(a, l)) / (eps_i * w(l));
    // With a gain, F = 0 may already keep the box (δ = 0): the solver's r is then rounding.
    if (optimised) {
      PairSimilarity gain_only = certified_pair(sys, w, eps_i, eps_j, Eigen::MatrixXd::Zero(p, n), K);
      if (gain_only.feasible) {
        gain_only.sdp_solves = solves;
        return gain_only;
      }
    }
    PairSimilarity candidate = certified_pair(sys, w, eps_i, eps_j, F, K);
    if (candidate.feasible) {
      candidate.sdp_solves = solves;
      return candidate;
    }
    failure = candidate.failure;
  }
  pair.failure = failure;
  pair.sdp_solves = solves;
  return pair;
}

LayerSimilarity quantify_box_layers(const SimilarityInput& input) {
  SimilarityInput checked = input;
  checked.shape = RelationShape::ellipsoid;
  checked.feedback = FeedbackMode::none;
  checked.D.reset();
  validate_similarity_input(checked);
  if (input.D) throw Error("similarity: a box relation takes no D (D weighs an ellipsoid)");
  const Eigen::VectorXd w = box_widths(input);
  const std::size_t L = input.epsilon.size();
  std::vector<PairSimilarity> pairs(L * L);  // each pair once: assemble_layers asks in row order
  for (std::size_t i = 0; i < L; ++i)
    for (std::size_t j = 0; j < L; ++j) pairs[i * L + j] = quantify_box_pair(input, w, input.epsilon[i], input.epsilon[j]);
  std::size_t next = 0;
  LayerSimilarity result = assemble_layers(input, ErrorSet::box_set(w), [&](double, double) { return pairs[next++]; });
  if (input.feedback == FeedbackMode::optimised) {  // the gains, zero where a pair is infeasible
    result.K.assign(L, std::vector<Eigen::MatrixXd>(L));
    for (std::size_t i = 0; i < L; ++i)
      for (std::size_t j = 0; j < L; ++j) {
        const PairSimilarity& pair = pairs[i * L + j];
        result.K[i][j] = pair.feasible ? pair.K : Eigen::MatrixXd::Zero(input.B.cols(), input.A.rows());
      }
  }
  return result;
}

}  // namespace mlsr
