#include "common/files/policy_table.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/files/best_layer.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/files/hdf5_input.hpp"
#include "common/files/hdf5_io.hpp"
#include "common/files/reduction_file.hpp"

namespace mlsr {

Eigen::VectorXd PolicyTable::cell_point(std::int64_t cell) const {
  const Eigen::VectorXd x = frame * centers.row(cell).transpose();
  return reduction ? reduction->model.embed(x) : x;
}

InitialDecision initial_decision(const PolicyTable& t, const Eigen::VectorXd& x0_given) {
  InitialDecision d;
  // With a reduction the grid's point is x_r0 = P⁺(x0 − c) and the letter the full output's.
  const Eigen::VectorXd x0 = t.reduction ? t.reduction->model.reduce(x0_given) : x0_given;
  const Eigen::VectorXd z = t.frame.transpose() * x0;
  if (!((x0.array() >= t.state_lower.array()).all() && (x0.array() <= t.state_upper.array()).all())) return d;
  d.cell = t.cell_of(z);
  if (d.cell < 0) return d;
  const Eigen::VectorXd y0 = t.reduction ? Eigen::VectorXd(t.reduction->model.C * x0_given) : Eigen::VectorXd(t.C * z);
  d.dfa_state = t.dfa.next(t.dfa.initial, letter_at(y0, t.regions));
  if (t.dfa.accepting[static_cast<size_t>(d.dfa_state)]) {
    d.lower_bound = d.horizon_bound = 1.0;
    return d;
  }
  if (t.dfa.sink[static_cast<size_t>(d.dfa_state)]) return d;
  if (t.reduction && !in_reduced_relation(t.reduction->relation, x0_given - t.reduction->model.embed(x0),
                                          x0_given.cwiseAbs().maxCoeff()))
    return d;
  const Eigen::VectorXd error = z - t.centers.row(d.cell).transpose();
  const ErrorSet& set = t.set;
  const double gauge2 = gauge_squared(set, error);
  const double scale = std::max(z.cwiseAbs().maxCoeff(), t.centers.row(d.cell).cwiseAbs().maxCoeff());
  // The best layer containing (x̂, x0) (common/files/best_layer.hpp: ties → lowest layer).
  BestLayer best;
  for (int i = 0; i < t.num_layers(); ++i)
    if (within(set, gauge2, t.epsilon(i), scale) && t.present(i, d.cell, d.dfa_state))
      best.offer(i, t.value[static_cast<size_t>(t.index(i, d.dfa_state, d.cell))]);
  if (best.layer >= 0) {
    d.layer = best.layer;
    d.lower_bound = best.value;
    d.input = t.input[static_cast<size_t>(t.index(best.layer, d.dfa_state, d.cell))];
    // The controller starts in this layer, so its bound within the horizon is this layer's.
    d.horizon_bound = t.horizon_value.empty()
                          ? d.lower_bound
                          : t.horizon_value[static_cast<size_t>(t.index(best.layer, d.dfa_state, d.cell))];
  }
  return d;
}

PolicySummary summarize_policy(const PolicyTable& t) {
  PolicySummary s;
  double sum = 0.0;
  std::int64_t inside = 0;
  for (size_t c = 0; c < t.initial_lower_bound.size(); ++c) {
    s.max_initial_lower_bound = std::max(s.max_initial_lower_bound, t.initial_lower_bound[c]);
    if (c < t.inside.size() && t.inside[c]) {
      sum += t.initial_lower_bound[c];
      ++inside;
    }
  }
  s.mean_initial_lower_bound = inside ? sum / static_cast<double>(inside) : 0.0;
  if (t.initial_state) {
    s.at_initial_state = initial_decision(t, *t.initial_state);
    if (t.threshold) s.threshold_met = s.at_initial_state->lower_bound >= *t.threshold;
  }
  return s;
}

namespace {

Eigen::MatrixXd region_bounds(const std::vector<Region>& regions, bool upper, int q) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(regions.size()), q);
  for (size_t k = 0; k < regions.size(); ++k)
    m.row(static_cast<Eigen::Index>(k)) = (upper ? regions[k].box.upper : regions[k].box.lower).transpose();
  return m;
}

std::vector<std::int32_t> to_int32(const std::vector<int>& v) { return {v.begin(), v.end()}; }

}  // namespace

// The interface (SPEC §15): /layers/K (L×L×m×n, grid frame), /inputs/margin, /inputs/lower,
// /inputs/upper (U); written only with an interface.
static void write_interface(Hdf5Writer& w, const PolicyTable& t) {
  const auto L = static_cast<std::int64_t>(t.num_layers());
  const auto m = t.B.cols(), n = t.A.rows();
  std::vector<double> K;
  for (const Eigen::MatrixXd& k : t.K)
    for (Eigen::Index a = 0; a < m; ++a)
      for (Eigen::Index b = 0; b < n; ++b) K.push_back(k(a, b));
  w.array("/layers/K", K, {L, L, m, n});
  w.vector("/inputs/margin", t.input_margin);
  w.vector("/inputs/lower", t.input_lower);
  w.vector("/inputs/upper", t.input_upper);
}

namespace {

// The writer's groups, in the order they are written (the file's layout: docs/policy-format.md).
void write_model_and_grid(Hdf5Writer& w, const PolicyTable& t) {
  const std::int64_t N = t.num_cells();
  w.matrix("/model/A", t.A);
  w.matrix("/model/B", t.B);
  w.matrix("/model/C", t.C);
  w.matrix("/model/Bw", t.Bw);
  w.vector("/model/offset", t.offset);
  w.vector("/model/noise_std", t.noise_std);
  w.matrix("/model/frame", t.frame);
  w.vector("/model/state_lower", t.state_lower);
  w.vector("/model/state_upper", t.state_upper);

  w.vector("/grid/lower", t.grid_lower);
  w.vector("/grid/upper", t.grid_upper);
  w.vector("/grid/widths", t.widths);
  w.array("/grid/cells", t.cells, {static_cast<std::int64_t>(t.cells.size())});
  w.array("/grid/inside", t.inside, {N});
  w.matrix("/grid/centers", t.centers);
  w.matrix("/inputs/points", t.inputs);
}

void write_dfa_and_regions(Hdf5Writer& w, const PolicyTable& t) {
  const auto Q = static_cast<std::int64_t>(t.num_states());
  w.strings("/dfa/ap", t.dfa.ap);
  w.strings("/dfa/formula", {t.dfa.formula});
  w.array("/dfa/transitions", to_int32(t.dfa.transitions), {Q, static_cast<std::int64_t>(t.dfa.num_letters())});
  w.scalar("/dfa/initial", static_cast<std::int64_t>(t.dfa.initial));
  w.array("/dfa/accepting", t.dfa.accepting, {Q});
  w.array("/dfa/sink", t.dfa.sink, {Q});
  std::vector<std::string> names;
  for (const auto& r : t.regions) names.push_back(r.name);
  w.strings("/regions/names", names);
  w.matrix("/regions/lower", region_bounds(t.regions, false, static_cast<int>(t.C.rows())));
  w.matrix("/regions/upper", region_bounds(t.regions, true, static_cast<int>(t.C.rows())));
}

void write_layers(Hdf5Writer& w, const PolicyTable& t) {
  const auto L = static_cast<std::int64_t>(t.num_layers());
  const auto Q = static_cast<std::int64_t>(t.num_states());
  const std::int64_t N = t.num_cells();
  w.vector("/layers/epsilon", t.epsilon);
  w.strings("/layers/shape", {relation_shape_name(t.set.shape)});
  if (t.set.shape == RelationShape::box) w.vector("/layers/box", t.set.box);
  else w.matrix("/layers/D", t.set.D);
  w.matrix("/layers/delta", t.delta);
  w.matrix("/layers/r", t.r);
  w.matrix("/layers/lambda", t.lambda);
  const auto p = t.Bw.cols(), n = t.A.rows();
  std::vector<double> F;
  for (std::int64_t i = 0; i < L; ++i)
    for (std::int64_t j = 0; j < L; ++j) {
      const Eigen::MatrixXd& f = t.gain(static_cast<int>(i), static_cast<int>(j));
      for (Eigen::Index a = 0; a < p; ++a)
        for (Eigen::Index b = 0; b < n; ++b) F.push_back(f(a, b));
    }
  w.array("/layers/F", F, {L, L, p, n});
  if (!t.K.empty()) write_interface(w, t);
  w.array("/layers/cover", t.cover, {L, N});
  w.array("/layers/dfa_states", t.state_present, {L, Q});
  w.scalar("/layers/optimised_switching", static_cast<std::int64_t>(t.optimised_switching));
}

void write_policy_and_result(Hdf5Writer& w, const PolicyTable& t) {
  const auto L = static_cast<std::int64_t>(t.num_layers());
  const auto Q = static_cast<std::int64_t>(t.num_states());
  const std::int64_t N = t.num_cells();
  w.array("/policy/value", t.value, {L, Q, N});
  w.array("/policy/input", t.input, {L, Q, N});
  w.array("/policy/next_layer", t.next_layer, {L, Q, N});
  if (!t.expected_steps.empty()) w.array("/policy/expected_steps", t.expected_steps, {L, Q, N});
  if (t.progress_slack > 0.0) {  // docs/solver.md, "Steps to acceptance"
    w.scalar("/progress/slack", t.progress_slack);
    w.scalar("/progress/drop", t.progress_drop);
    w.scalar("/progress/initial_drop", t.progress_initial_drop);
    w.scalar("/progress/sweeps", t.progress_sweeps);
    w.scalar("/progress/evaluation_sweeps", t.progress_evaluation_sweeps);
  }
  w.array("/result/initial_lower_bound", t.initial_lower_bound, {N});
  if (t.horizon > 0) {  // synth/dp/horizon_bound.hpp
    w.scalar("/result/horizon", t.horizon);
    w.scalar("/result/horizon_sweeps", t.horizon_sweeps);
    w.array("/policy/horizon_value", t.horizon_value, {L, Q, N});
    w.array("/result/initial_horizon_bound", t.initial_horizon_bound, {N});
  }
  w.array("/result/initial_layer", t.initial_layer, {N});
  w.array("/result/initial_dfa_state", t.initial_dfa_state, {N});
}

void write_convergence_and_abstraction(Hdf5Writer& w, const PolicyTable& t) {
  w.scalar("/convergence/iterations", t.iterations);
  w.scalar("/convergence/converged", static_cast<std::int64_t>(t.converged));
  w.scalar("/convergence/residual", t.residual);
  w.scalar("/convergence/evaluation_iterations", t.evaluation_iterations);
  w.scalar("/convergence/evaluation_converged", static_cast<std::int64_t>(t.evaluation_converged));
  w.scalar("/convergence/evaluation_residual", t.evaluation_residual);
  w.scalar("/convergence/seconds", t.synthesis_seconds);
  w.scalar("/convergence/certified", static_cast<std::int64_t>(t.certified));
  w.scalar("/convergence/extrapolations_accepted", t.extrapolations_accepted);
  w.scalar("/convergence/extrapolations_rejected", t.extrapolations_rejected);
  w.scalar("/convergence/policy_steps_accepted", t.policy_steps_accepted);
  w.scalar("/convergence/policy_steps_rejected", t.policy_steps_rejected);
  w.scalar("/convergence/policy_sweeps", t.policy_sweeps);
  w.scalar("/convergence/gap", t.gap);
  w.scalar("/convergence/upper_iterations", t.upper_iterations);
  w.strings("/abstraction/method", {t.abstraction_method});
  if (t.abstraction_method == "separable") w.strings("/abstraction/separable_threshold", {t.separable_threshold});
  if (t.abstraction_method == "block") w.strings("/abstraction/blocks", {t.abstraction_blocks});
  w.scalar("/abstraction/tolerance", t.truncation_tolerance);
  w.scalar("/abstraction/max_truncated_mass", t.max_truncated_mass);
  w.scalar("/abstraction/dropped_mass_bound", t.max_truncation_bound);
}

}  // namespace

void write_policy_file(const std::string& path, const PolicyTable& t) {
  AtomicFile atomic(path);
  atomic.write([&](const std::string& temporary) {
    Hdf5Writer w(temporary);
    w.attribute("mlsr_version", t.mlsr_version);
    w.attribute("problem", t.problem_text);
    w.attribute("problem_name", t.problem_name);
    w.attribute("format", policy_file_format);

    write_model_and_grid(w, t);
    write_dfa_and_regions(w, t);
    write_layers(w, t);
    write_policy_and_result(w, t);
    write_convergence_and_abstraction(w, t);
    w.scalar("/verify/samples", t.verify.samples);
    w.scalar("/verify/horizon", t.verify.horizon);
    w.scalar("/verify/seed", static_cast<std::int64_t>(t.verify.seed));
    w.scalar("/verify/confidence", t.verify.confidence);
    Eigen::MatrixXd points(static_cast<Eigen::Index>(t.verify.initial_states.size()), t.user_state_dim());
    for (size_t k = 0; k < t.verify.initial_states.size(); ++k)
      points.row(static_cast<Eigen::Index>(k)) = t.verify.initial_states[k].transpose();
    w.matrix("/verify/initial_states", points);
    if (t.initial_state) w.vector("/problem/initial_state", *t.initial_state);
    if (t.threshold) w.scalar("/problem/threshold", *t.threshold);
    if (t.reduction) write_reduction_group(w, *t.reduction);
    w.close();
  });
  atomic.commit();
}

// The reader, one function per group: each checks its datasets' presence, type,
// shape against the dimensions read before it, and value range (hdf5_input.hpp).
namespace {

// The dimensions every later group is checked against.
struct PolicyDims {
  Extent n{"n", 0}, m{"m", 0}, q{"q", 0}, p{"p", 0}, N{"cells", 0}, M{"inputs", 0}, Q{"Q", 0}, L{"L", 0};
  Extent letters{"2^|AP|", 0}, atoms{"|AP|", 0};
};

void read_model_group(const Hdf5Input& in, PolicyTable& t, PolicyDims& d) {
  std::vector<std::int64_t> shape;
  in.reals("/model/A", {Extent::any("n"), Extent::any("n")}, ValueRange::finite(), &shape);
  if (shape[0] != shape[1] || shape[0] < 1 || shape[0] > 16)
    in.fail("/model/A", "has shape (" + std::to_string(shape[0]) + ", " + std::to_string(shape[1]) +
                            "); expected a square n × n matrix with 1 ≤ n ≤ 16");
  d.n.size = shape[0];
  t.A = in.matrix("/model/A", d.n, d.n);
  t.B = in.matrix("/model/B", d.n, Extent::any("m"));
  d.m.size = t.B.cols();
  t.C = in.matrix("/model/C", Extent::any("q"), d.n);
  d.q.size = t.C.rows();
  t.Bw = in.matrix("/model/Bw", d.n, Extent::any("p"));
  d.p.size = t.Bw.cols();
  t.offset = in.vector("/model/offset", d.n);
  t.noise_std = in.vector("/model/noise_std", d.n, ValueRange::positive());
  t.frame = in.matrix("/model/frame", d.n, d.n);
  t.state_lower = in.vector("/model/state_lower", d.n);
  t.state_upper = in.vector("/model/state_upper", d.n);
  if (!(t.state_lower.array() <= t.state_upper.array()).all())
    in.fail("/model/state_upper", "lies below /model/state_lower on some axis; expected lower ≤ upper");
}

void read_grid_group(const Hdf5Input& in, PolicyTable& t, PolicyDims& d) {
  t.grid_lower = in.vector("/grid/lower", d.n);
  t.grid_upper = in.vector("/grid/upper", d.n);
  if (!(t.grid_lower.array() < t.grid_upper.array()).all())
    in.fail("/grid/upper", "is not above /grid/lower on every axis; expected lower < upper");
  t.widths = in.vector("/grid/widths", d.n, ValueRange::positive());
  t.cells = in.integers("/grid/cells", {d.n}, 1, std::numeric_limits<std::int32_t>::max());
  std::int64_t N = 1;
  for (const std::int32_t c : t.cells) {
    N *= c;
    if (N > std::numeric_limits<std::int32_t>::max()) in.fail("/grid/cells", "multiply to more than 2^31 cells; expected fewer");
  }
  d.N.size = N;
  t.inside = in.flags("/grid/inside", {d.N});
  t.centers = in.matrix("/grid/centers", d.N, d.n);
  t.inputs = in.matrix("/inputs/points", Extent::any("inputs"), d.m);
  d.M.size = t.inputs.rows();
  if (d.M.size < 1) in.fail("/inputs/points", "has no rows; expected at least one input point");
}

void read_dfa_group(const Hdf5Input& in, PolicyTable& t, PolicyDims& d) {
  t.dfa.ap = in.strings("/dfa/ap", Extent::any("|AP|"));
  if (t.dfa.ap.size() > 16) in.fail("/dfa/ap", "has " + std::to_string(t.dfa.ap.size()) + " atoms; expected at most 16");
  d.atoms.size = static_cast<std::int64_t>(t.dfa.ap.size());
  d.letters.size = std::int64_t{1} << t.dfa.ap.size();
  t.dfa.formula = in.strings("/dfa/formula", {"", 1}).front();
  std::vector<std::int64_t> shape;
  in.integers("/dfa/transitions", {Extent::any("Q"), d.letters}, std::numeric_limits<std::int32_t>::min(),
              std::numeric_limits<std::int32_t>::max(), &shape);
  d.Q.size = shape[0];
  if (d.Q.size < 1) in.fail("/dfa/transitions", "has no rows; expected at least one DFA state");
  const auto transitions = in.integers("/dfa/transitions", {d.Q, d.letters}, 0, d.Q.size - 1);
  t.dfa.transitions.assign(transitions.begin(), transitions.end());
  t.dfa.num_states = static_cast<int>(d.Q.size);
  t.dfa.initial = static_cast<int>(in.integer("/dfa/initial", 0, d.Q.size - 1));
  t.dfa.accepting = in.flags("/dfa/accepting", {d.Q});
  t.dfa.sink = in.flags("/dfa/sink", {d.Q});

  // Region k is letter bit k: the regions are the atoms, in order.
  const auto names = in.strings("/regions/names", d.atoms);
  for (size_t k = 0; k < names.size(); ++k)
    if (names[k] != t.dfa.ap[k])
      in.fail("/regions/names", "lists '" + names[k] + "' at position " + std::to_string(k) + "; expected the atom '" +
                                    t.dfa.ap[k] + "' of /dfa/ap");
  const Eigen::MatrixXd lower = in.matrix("/regions/lower", d.atoms, d.q, ValueRange::at_least(-std::numeric_limits<double>::infinity(), false));
  const Eigen::MatrixXd upper = in.matrix("/regions/upper", d.atoms, d.q, ValueRange::at_least(-std::numeric_limits<double>::infinity(), false));
  for (size_t k = 0; k < names.size(); ++k)
    t.regions.push_back({names[k], Box{lower.row(static_cast<Eigen::Index>(k)).transpose(), upper.row(static_cast<Eigen::Index>(k)).transpose()}});
}

// /layers/shape (absent in older files: the ellipsoid) and its D or box, validated as the
// relation requires: D symmetric positive definite or w > 0, and the output condition
// (CᵀC ⪯ D, or Σ_l |C_kl| w_l ≤ 1) by its one rule (common/spec/relation.hpp).
void read_error_set(const Hdf5Input& in, PolicyTable& t, const PolicyDims& d) {
  RelationShape shape = RelationShape::ellipsoid;
  if (in.has("/layers/shape")) {
    const std::string name = in.strings("/layers/shape", {"", 1}).front();
    const auto parsed = parse_relation_shape(name);
    if (!parsed) in.fail("/layers/shape", "is '" + name + "'; expected \"ellipsoid\" or \"box\"");
    shape = *parsed;
  }
  double ratio = 0.0;
  if (shape == RelationShape::box) {
    t.set = ErrorSet::box_set(in.vector("/layers/box", d.n, ValueRange::positive()));
    ratio = output_condition_ratio(t.C, t.set);
    if (!satisfies_output_condition(ratio))
      in.fail("/layers/box", "violates Σ_l |C_kl| w_l ≤ 1 (largest row sum " + std::to_string(ratio) + "); expected ≤ 1");
    return;
  }
  const Eigen::MatrixXd D = in.matrix("/layers/D", d.n, d.n);
  const WeightingDefect defect = weighting_matrix_defect(D, t.C);
  if (defect == WeightingDefect::not_symmetric || defect == WeightingDefect::not_positive_definite)
    in.fail("/layers/D", "is not symmetric positive definite; expected D ≻ 0 with CᵀC ⪯ D");
  ratio = output_condition_ratio(t.C, D);
  if (!satisfies_output_condition(ratio))
    in.fail("/layers/D", "violates CᵀC ⪯ D (the largest eigenvalue of (CᵀC, D) is " + std::to_string(ratio) + "); expected ≤ 1");
  t.set = ErrorSet::ellipsoid(D);
}

// /layers/K and the actuator box, validated: Û inside U shrunk by the margin, and every
// K_ij's input excursion on ε_i S (the relation's input_excursion) within the margin.
void read_interface(const Hdf5Input& in, PolicyTable& t, const PolicyDims& d) {
  if (!in.has("/layers/K")) return;
  const std::vector<double> K = in.reals("/layers/K", {d.L, d.L, d.m, d.n}, ValueRange::finite());
  const auto L = d.L.size, m = d.m.size, n = d.n.size;
  for (std::int64_t ij = 0; ij < L * L; ++ij) {
    Eigen::MatrixXd k(m, n);
    for (std::int64_t a = 0; a < m; ++a)
      for (std::int64_t b = 0; b < n; ++b) k(a, b) = K[static_cast<size_t>((ij * m + a) * n + b)];
    t.K.push_back(k);
  }
  t.input_margin = in.vector("/inputs/margin", d.m, ValueRange::positive());
  t.input_lower = in.vector("/inputs/lower", d.m);
  t.input_upper = in.vector("/inputs/upper", d.m);
  for (Eigen::Index a = 0; a < m; ++a) {
    const double slack = 1e-9 * (1.0 + std::abs(t.input_lower(a)) + std::abs(t.input_upper(a)));
    if (!(t.inputs.col(a).minCoeff() >= t.input_lower(a) + t.input_margin(a) - slack) ||
        !(t.inputs.col(a).maxCoeff() <= t.input_upper(a) - t.input_margin(a) + slack))
      in.fail("/inputs/margin", "does not fit: the abstract inputs on axis " + std::to_string(a + 1) +
                                    " reach beyond [lower + margin, upper − margin] of /inputs/lower, /inputs/upper");
  }
  const ErrorSet& set = t.set;
  for (std::int64_t i = 0; i < L; ++i)
    for (std::int64_t j = 0; j < L; ++j)
      for (Eigen::Index a = 0; a < m; ++a) {
        const double excursion = input_excursion(set, t.epsilon(i), t.K[static_cast<size_t>(i * L + j)].row(a));
        if (!(excursion <= t.input_margin(a) * (1.0 + 1e-9)))
          in.fail("/layers/K", "moves input " + std::to_string(a + 1) + " by up to " + std::to_string(excursion) +
                                   " on layer " + std::to_string(i + 1) + "'s relation (pair " + std::to_string(i + 1) +
                                   "→" + std::to_string(j + 1) + "), more than /inputs/margin = " +
                                   std::to_string(t.input_margin(a)) + "; expected ≤ the margin");
      }
}

void read_layers_group(const Hdf5Input& in, PolicyTable& t, PolicyDims& d) {
  t.epsilon = in.vector("/layers/epsilon", Extent::any("L"), ValueRange::positive());
  d.L.size = t.epsilon.size();
  if (d.L.size < 1) in.fail("/layers/epsilon", "is empty; expected at least one layer");
  for (Eigen::Index i = 1; i < t.epsilon.size(); ++i)
    if (!(t.epsilon(i) < t.epsilon(i - 1)))
      in.fail("/layers/epsilon", "is not strictly decreasing at index " + std::to_string(i) + "; expected ε_1 > … > ε_L");
  read_error_set(in, t, d);
  t.delta = in.matrix("/layers/delta", d.L, d.L, ValueRange::probability());
  t.r = in.matrix("/layers/r", d.L, d.L, ValueRange::at_least(0.0, false));
  // λ_ij ∈ [0, α_ij²], α_ij = ε_j / ε_i (SPEC §5; 0 for an infeasible pair), up to rounding.
  t.lambda = in.matrix("/layers/lambda", d.L, d.L, ValueRange::nonnegative());
  for (Eigen::Index i = 0; i < t.lambda.rows(); ++i)
    for (Eigen::Index j = 0; j < t.lambda.cols(); ++j) {
      const double alpha = t.epsilon(j) / t.epsilon(i);
      if (t.lambda(i, j) > alpha * alpha * (1.0 + 1e-9))
        in.fail("/layers/lambda", "holds " + std::to_string(t.lambda(i, j)) + " at (" + std::to_string(i) + ", " +
                                      std::to_string(j) + "); expected λ_ij in [0, (ε_j/ε_i)²] = [0, " +
                                      std::to_string(alpha * alpha) + "]");
    }
  const std::vector<double> F = in.reals("/layers/F", {d.L, d.L, d.p, d.n}, ValueRange::finite());
  const auto L = d.L.size, p = d.p.size, n = d.n.size;
  for (std::int64_t ij = 0; ij < L * L; ++ij) {
    Eigen::MatrixXd f(p, n);
    for (std::int64_t a = 0; a < p; ++a)
      for (std::int64_t b = 0; b < n; ++b) f(a, b) = F[static_cast<size_t>((ij * p + a) * n + b)];
    t.F.push_back(f);
  }
  read_interface(in, t, d);
  t.cover = in.flags("/layers/cover", {d.L, d.N});
  t.state_present = in.flags("/layers/dfa_states", {d.L, d.Q});
  t.optimised_switching = in.integer("/layers/optimised_switching", 0, 1) != 0;
}

void read_policy_group(const Hdf5Input& in, PolicyTable& t, const PolicyDims& d) {
  t.value = in.reals("/policy/value", {d.L, d.Q, d.N}, ValueRange::probability());
  t.input = in.integers("/policy/input", {d.L, d.Q, d.N}, -1, d.M.size - 1);
  t.next_layer = in.integers("/policy/next_layer", {d.L, d.Q, d.N}, -1, d.L.size - 1);
  // Written by the progress optimisation (docs/solver.md); absent otherwise and in older files.
  if (in.has("/policy/expected_steps"))
    t.expected_steps = in.reals("/policy/expected_steps", {d.L, d.Q, d.N}, ValueRange::at_least(0.0, false));
  if (in.has("/progress/slack")) {
    t.progress_slack = in.real("/progress/slack", ValueRange::between(0.0, 1.0));
    t.progress_drop = in.real("/progress/drop", ValueRange::between(0.0, 1.0));
    t.progress_initial_drop = in.real("/progress/initial_drop", ValueRange::between(0.0, 1.0));
    const auto max64 = std::numeric_limits<std::int64_t>::max();
    t.progress_sweeps = in.integer("/progress/sweeps", 0, max64);
    t.progress_evaluation_sweeps = in.integer("/progress/evaluation_sweeps", 0, max64);
  }
  t.initial_lower_bound = in.reals("/result/initial_lower_bound", {d.N}, ValueRange::probability());
  // Written since the bound within the horizon (synth/dp/horizon_bound.hpp); older files lack it.
  if (in.has("/result/horizon")) {
    const auto max64 = std::numeric_limits<std::int64_t>::max();
    t.horizon = in.integer("/result/horizon", 1, max64);
    t.horizon_sweeps = in.integer("/result/horizon_sweeps", 0, 2 * t.horizon);  // u_k, then V_H (synth/dp/horizon_bound.hpp)
    t.horizon_value = in.reals("/policy/horizon_value", {d.L, d.Q, d.N}, ValueRange::probability());
    t.initial_horizon_bound = in.reals("/result/initial_horizon_bound", {d.N}, ValueRange::probability());
    // A bound within H steps is one on "eventually" too: never above the bound itself.
    for (size_t k = 0; k < t.horizon_value.size(); ++k)
      if (t.horizon_value[k] > t.value[k])
        in.fail("/policy/horizon_value", "is " + std::to_string(t.horizon_value[k]) + " at index " + std::to_string(k) +
                                             ", above /policy/value there (" + std::to_string(t.value[k]) +
                                             "); expected a bound within the horizon at most the bound");
    for (size_t c = 0; c < t.initial_horizon_bound.size(); ++c)
      if (t.initial_horizon_bound[c] > t.initial_lower_bound[c])
        in.fail("/result/initial_horizon_bound",
                "is " + std::to_string(t.initial_horizon_bound[c]) + " at cell " + std::to_string(c) +
                    ", above /result/initial_lower_bound there (" + std::to_string(t.initial_lower_bound[c]) +
                    "); expected a bound within the horizon at most the bound");
  }
  t.initial_layer = in.integers("/result/initial_layer", {d.N}, -1, d.L.size - 1);
  t.initial_dfa_state = in.integers("/result/initial_dfa_state", {d.N}, -1, d.Q.size - 1);
}

void read_convergence_group(const Hdf5Input& in, PolicyTable& t) {
  const auto max64 = std::numeric_limits<std::int64_t>::max();
  t.iterations = in.integer("/convergence/iterations", 0, max64);
  t.converged = in.integer("/convergence/converged", 0, 1) != 0;
  t.residual = in.real("/convergence/residual", ValueRange::at_least(0.0, false));
  t.evaluation_iterations = in.integer("/convergence/evaluation_iterations", 0, max64);
  t.evaluation_converged = in.integer("/convergence/evaluation_converged", 0, 1) != 0;
  t.evaluation_residual = in.real("/convergence/evaluation_residual", ValueRange::at_least(0.0, false));
  t.synthesis_seconds = in.real("/convergence/seconds", ValueRange::nonnegative());
  // Written since the certified solver (docs/solver.md); older files lack them.
  if (in.has("/convergence/certified")) {
    t.certified = in.integer("/convergence/certified", 0, 1) != 0;
    t.extrapolations_accepted = in.integer("/convergence/extrapolations_accepted", 0, max64);
    t.extrapolations_rejected = in.integer("/convergence/extrapolations_rejected", 0, max64);
  }
  // Written since the counts of policy steps; older files lack them (read as 0).
  if (in.has("/convergence/policy_steps_accepted")) {
    t.policy_steps_accepted = in.integer("/convergence/policy_steps_accepted", 0, max64);
    t.policy_steps_rejected = in.integer("/convergence/policy_steps_rejected", 0, max64);
    t.policy_sweeps = in.integer("/convergence/policy_sweeps", 0, max64);
    if (t.policy_sweeps > t.iterations)
      in.fail("/convergence/policy_sweeps", "is " + std::to_string(t.policy_sweeps) + ", more than the " +
                                                std::to_string(t.iterations) + " sweeps of /convergence/iterations, " +
                                                "of which the policy steps' products are a part");
  }
  // Written since the interval check; older files lack them (no gap: −1).
  if (in.has("/convergence/gap")) {
    t.gap = in.real("/convergence/gap", ValueRange::between(-1.0, 1.0));
    if (t.gap < 0.0 && t.gap != -1.0)
      in.fail("/convergence/gap", "is " + std::to_string(t.gap) + "; expected a value in [0, 1], or -1 (no certified upper bound)");
    t.upper_iterations = in.integer("/convergence/upper_iterations", 0, max64);
  }
}

void read_abstraction_group(const Hdf5Input& in, PolicyTable& t) {
  if (in.has("/abstraction/method")) {
    const std::string method = in.strings("/abstraction/method", {"", 1}).front();
    if (method != "exact" && method != "separable" && method != "snapped" && method != "block")
      in.fail("/abstraction/method", "is '" + method + "'; expected one of \"exact\", \"separable\", \"snapped\", \"block\"");
    t.abstraction_method = method;
  }
  if (in.has("/abstraction/blocks")) t.abstraction_blocks = in.strings("/abstraction/blocks", {"", 1}).front();
  // Written with the separable method since the key exists; older files used "scaled".
  if (in.has("/abstraction/separable_threshold")) {
    const std::string threshold = in.strings("/abstraction/separable_threshold", {"", 1}).front();
    if (threshold != "scaled" && threshold != "tolerance")
      in.fail("/abstraction/separable_threshold", "is '" + threshold + "'; expected \"scaled\" or \"tolerance\"");
    t.separable_threshold = threshold;
  }
  t.truncation_tolerance = in.real("/abstraction/tolerance", ValueRange::nonnegative());
  t.max_truncated_mass = in.real("/abstraction/max_truncated_mass", ValueRange::nonnegative());
  t.max_truncation_bound = in.real("/abstraction/dropped_mass_bound", ValueRange::nonnegative());
}

// Initial states are the user's (full) states: n, or the full model's dimension when reduced.
void read_verify_group(const Hdf5Input& in, PolicyTable& t, const Extent& n) {
  const auto max64 = std::numeric_limits<std::int64_t>::max();
  t.verify.samples = in.integer("/verify/samples", 1, max64);
  t.verify.horizon = in.integer("/verify/horizon", 1, max64);
  t.verify.seed = static_cast<std::uint64_t>(in.integer("/verify/seed", std::numeric_limits<std::int64_t>::min(), max64));
  t.verify.confidence = in.real("/verify/confidence", ValueRange::between(0.0, 1.0));
  const Eigen::MatrixXd points = in.matrix("/verify/initial_states", Extent::any(), n);
  for (Eigen::Index k = 0; k < points.rows(); ++k) t.verify.initial_states.push_back(points.row(k).transpose());
  if (in.has("/problem/initial_state")) t.initial_state = in.vector("/problem/initial_state", n);
  if (in.has("/problem/threshold")) t.threshold = in.real("/problem/threshold", ValueRange::probability());
}

}  // namespace

PolicyTable read_policy_file(const std::string& path) {
  const Hdf5Input in(path, policy_file_format, "an mlsr policy file", "write one with `mlsr synth`");
  PolicyTable t;
  t.mlsr_version = in.attribute("mlsr_version");
  t.problem_text = in.attribute("problem");
  t.problem_name = in.attribute("problem_name");
  PolicyDims d;
  read_model_group(in, t, d);
  read_grid_group(in, t, d);
  read_dfa_group(in, t, d);
  read_layers_group(in, t, d);
  read_policy_group(in, t, d);
  read_convergence_group(in, t);
  read_abstraction_group(in, t);
  if (in.has("/reduction"))
    t.reduction = read_reduction_group(in.reader(), path, t.A.rows(), t.B.cols(), t.C.rows(), t.epsilon.size());
  read_verify_group(in, t, t.reduction ? Extent{"full n", t.user_state_dim()} : d.n);
  return t;
}

}  // namespace mlsr
