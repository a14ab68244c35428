#include "synth/pipeline/synthesis.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "common/core/error.hpp"
#include "common/core/memory.hpp"
#include "synth/pipeline/distributed_dp.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/progress_stage.hpp"
#include "synth/relation/similarity_box.hpp"
#include "mlsr/version.hpp"

namespace mlsr {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::int64_t memory_limit(const SynthesisOptions& options) {
  return options.memory_limit_bytes > 0 ? options.memory_limit_bytes : default_memory_limit_bytes();
}

}  // namespace

Dfa problem_dfa(const Problem& problem) {
  try {
    return build_dfa(problem.formula, problem.atom_names());
  } catch (const Error& e) {
    throw Error(problem.source_path + ": key 'spec.formula': " + e.what(), e.kind());
  }
}

AbstractionChoice problem_abstraction_choice(const Problem& problem, const LinearModel& model, const Grid& grid,
                                             const Dfa& dfa, std::int64_t memory_limit_bytes) {
  const int active = dfa.num_active();
  // The points themselves: the separable estimate counts the inputs that share stages.
  const Eigen::MatrixXd inputs = make_input_points(problem.input_space, problem.input_points);
  std::vector<std::uint8_t> live;  // the block estimate's (only where the block mode may apply)
  if (grid.dim() >= 2 && model_blocks(model).size() >= 2) live = live_cells(problem.regions, model, grid, dfa);
  return choose_abstraction_method(problem.abstraction_method, model, grid, inputs, problem.truncation_tolerance,
                                   problem.num_layers() * active,
                                   memory_limit_bytes > 0 ? memory_limit_bytes : default_memory_limit_bytes(),
                                   problem_separable_options(problem), problem.auto_block, expected_dp_sweeps(dfa),
                                   live.empty() ? nullptr : &live);
}

SimilarityInput similarity_input(const Problem& problem, const LinearModel& model, const Grid& grid,
                                 AbstractionMethod method) {
  SimilarityInput in;
  in.A = model.A;
  in.Bw = model.Bw;
  in.C = model.C;
  in.cell_widths = method == AbstractionMethod::snapped ? snapped_deviation_widths(grid) : grid.widths;
  for (const auto& layer : problem.layers) in.epsilon.push_back(layer.epsilon);
  if (problem.D) in.D = model.frame.transpose() * *problem.D * model.frame;
  in.lambda_grid = problem.lambda_grid;
  in.shape = problem.similarity_shape;
  if (problem.similarity_box) {
    // A box is axis-aligned in the frame it is given in: the state frame must be the grid's.
    if (!model.frame.isIdentity(0.0))
      throw Error(problem.source_path + ": key 'similarity.box': the noise covariance is not diagonal, so the grid "
                  "lives in a rotated frame where the given box is not a box; expected no box (it is then computed in "
                  "the grid frame) or a model whose Bw Bwᵀ is diagonal");
    in.box = *problem.similarity_box;
  }
  in.feedback = problem.interface.feedback;
  if (in.feedback != FeedbackMode::none) {
    in.B = model.B;
    in.margin = problem.interface.margin;
    if (problem.interface.K) in.K = *problem.interface.K * model.frame;  // u = K (x − x̂) = K R (z − ẑ)
  }
  return in;
}

std::vector<SweepPoint> tradeoff_sweep(const Synthesis& s, int points) {
  const SimilarityInput input = similarity_input(s.grid_problem, s.model, s.grid, s.choice.method);
  const auto [smallest, largest] = std::minmax_element(input.epsilon.begin(), input.epsilon.end());
  return sweep_self_pair(input, sweep_epsilons(*smallest / 4, *largest * 1.5, points));
}


ReducedSetup reduced_setup(const Problem& problem) {
  ensure(problem.reduction.has_value(), "reduced_setup without [reduction]");
  ReducedSetup r;
  r.model = make_reduced_model(problem.model, *problem.reduction, problem.input_space, problem.source_path);
  r.grid_problem = reduced_grid_problem(problem, r.model);
  return r;
}

LinearModel grid_linear_model(const Problem& grid_problem, bool reduced) {
  if (!reduced) return make_linear_model(grid_problem.model);
  try {
    return make_linear_model(grid_problem.model);
  } catch (const Error& e) {
    throw Error(grid_problem.source_path + ": the reduced model of [reduction]: " + e.what(), e.kind());
  }
}

ReducedRelation quantify_reduction(const Problem& problem, const ReducedModel& model, const Problem& grid_problem,
                                   const LinearModel& grid_model, const ErrorSet& grid_set,
                                   double largest_epsilon) {
  // x_r lies within the largest layer's relation set (ellipsoid or box) of a cell centre
  // inside the box while the grid relation holds: enlarge the box by that set's half-widths.
  const Eigen::VectorXd half = bounding_half_widths(grid_set, grid_model.frame, largest_epsilon);
  const Box reduced_box{grid_problem.state_space.lower - half, grid_problem.state_space.upper + half};
  ReducedRelationOptions options;
  options.source = problem.source_path;
  options.interface_share = problem.reduction->interface_share;
  options.shape = problem.reduction->shape;
  return quantify_reduced_relation(model, reduced_box, problem.input_space, problem.reduction->truncation, options);
}

Box interface_input_box(const Problem& problem, const ReducedModel& model, const ReducedRelation& relation) {
  const Eigen::Index m = model.B.cols();
  const Eigen::VectorXd x_mid = 0.5 * (relation.reduced_lower + relation.reduced_upper);
  const Eigen::VectorXd x_half = 0.5 * (relation.reduced_upper - relation.reduced_lower);
  const ErrorSet relation_set = relation.error_set();
  Box box = problem.input_space;
  for (Eigen::Index k = 0; k < m; ++k) {
    const double q_mid = model.Q.row(k).dot(x_mid);
    const double q_half = model.Q.row(k).cwiseAbs().dot(x_half);
    // max over eᵀDe ≤ ε² of |K_k e| (the relation's input excursion); a relative 1e-9 up for rounding.
    const double k_half = input_excursion(relation_set, relation.epsilon, relation.K.row(k));
    const double margin = (q_half + k_half) * (1.0 + 1e-9) + 1e-12 * (std::abs(box.upper(k)) + std::abs(box.lower(k)));
    box.lower(k) = problem.input_space.lower(k) - q_mid + margin;
    box.upper(k) = problem.input_space.upper(k) - q_mid - margin;
    if (!(box.lower(k) <= box.upper(k))) {
      std::ostringstream msg;
      msg << problem.source_path << ": key 'inputs': the interface u = u_r + Q x_r + K_r e needs |Q x_r + K_r e| up to "
          << q_half + k_half << " (centred at " << q_mid << ") on input " << k + 1 << ", which leaves no room inside U = ["
          << problem.input_space.lower(k) << ", " << problem.input_space.upper(k)
          << "]; what would work: a wider [inputs] box, a smaller [state_space] box of x_r, or a projection with a "
             "smaller mismatch (smaller ε_r and K_r)";
      throw Error(msg.str());
    }
  }
  return box;
}

Box grid_input_box(const Problem& problem, const Box& reduced_inputs) {
  if (problem.interface.feedback == FeedbackMode::none) return reduced_inputs;
  const Eigen::VectorXd& margin = problem.interface.margin;
  Box box{reduced_inputs.lower + margin, reduced_inputs.upper - margin};
  for (Eigen::Index k = 0; k < margin.size(); ++k)
    if (!(box.lower(k) <= box.upper(k))) {
      std::ostringstream msg;
      msg << problem.source_path << ": key 'interface.margin': entry " << k + 1 << " is " << margin(k)
          << ", but the reduction's interface leaves only U_r = [" << reduced_inputs.lower(k) << ", "
          << reduced_inputs.upper(k) << "] for the grid's inputs on that axis (U shrunk by |Q x_r + K_r e|), so "
          << "Û = [lower + margin, upper − margin] is empty; what would work: a margin below "
          << 0.5 * (reduced_inputs.upper(k) - reduced_inputs.lower(k))
          << " (half of U_r's width), a wider [inputs] box, or a smaller reduction.interface_share";
      throw Error(msg.str());
    }
  return box;
}

namespace {

// stored_entries, max_truncated_mass and max_truncation_bound of the built abstraction.
void record_abstraction_figures(Synthesis& s) {
  std::visit(Overloaded{[&](const Abstraction& a) {
                          s.stored_entries = a.nonzeros();
                          s.max_truncated_mass = a.max_truncated_mass();
                          s.max_truncation_bound = a.max_truncation_bound();
                        },
                        [&](const SeparableAbstraction& a) {
                          s.stored_entries = a.factor_entries();
                          s.max_truncated_mass = a.max_truncated_mass;
                          s.max_truncation_bound = a.max_truncation_bound;
                        },
                        [&](const SnappedAbstraction& a) {
                          s.stored_entries = static_cast<std::int64_t>(a.target.size());
                          // Per-entry truncation is not tracked; the union bound is the only figure.
                          s.max_truncated_mass = a.max_truncation_bound;
                          s.max_truncation_bound = a.max_truncation_bound;
                        },
                        [&](const BlockAbstraction& a) {
                          s.stored_entries = a.stored_entries();
                          s.max_truncated_mass = a.max_truncated_mass;
                          s.max_truncation_bound = a.max_truncation_bound;
                        }},
             s.abstraction);
}

}  // namespace

GridSetup grid_setup(const Problem& problem) {
  GridSetup g;
  try {  // a model or grid that cannot be abstracted is reported with the file it came from
    if (problem.reduction) g.reduced = reduced_setup(problem);
    g.grid_problem = g.reduced ? g.reduced->grid_problem : problem;
    g.model = grid_linear_model(g.grid_problem, g.reduced.has_value());
    g.grid = make_grid(g.grid_problem, g.model);
  } catch (const Error& e) {
    throw Error(problem.source_path + ": " + e.what(), e.kind());
  }
  return g;
}

namespace {

// The slab of this rank (distributed) and the abstraction method: auto sees the memory of all
// ranks together (the choice is the same on every rank).
void choose_method(Synthesis& s, std::int64_t limit, Communicator* comm) {
  const Problem& gp = s.grid_problem;
  if (comm) {
    if (gp.gauss_seidel)
      throw Error(gp.source_path + ": key 'synthesis.sweep': \"gauss-seidel\" is serial; a distributed run "
                  "(mpirun) needs \"jacobi\" (the default)");
    s.slab = slab_of(s.grid.cells, comm->rank(), comm->size());
  }
  s.choice = problem_abstraction_choice(gp, s.model, s.grid, s.dfa, comm ? limit * comm->size() : limit);
}

// With a [reduction]: the grid layers' similarity (its D fixes the box of x_r the reduction
// covers), the reduction's relation, and Û (U shrunk by the interface) in s.grid_problem —
// all before the abstraction is built.
void quantify_reduction_stage(Synthesis& s, const Problem& problem, const ReducedSetup& reduced,
                              const SynthesisOptions& options) {
  const Problem& gp = s.grid_problem;
  const auto ts = Clock::now();
  if (gp.layers.empty())
    throw Error(problem.source_path + ": [reduction] needs [[layers]] or [layers_auto] (the layer search)");
  s.similarity = quantify_layers(similarity_input(gp, s.model, s.grid, s.choice.method));
  ReductionRecord record;
  record.model = reduced.model;
  record.cover_epsilon = problem.reduction->cover_epsilon.value_or(gp.layers.front().epsilon);
  record.cover_set = layer_error_set(s.similarity);
  record.relation = quantify_reduction(problem, reduced.model, gp, s.model, record.cover_set, record.cover_epsilon);
  record.input_lower = problem.input_space.lower;
  record.input_upper = problem.input_space.upper;
  // U_r for u_r; with a grid interface u_r = û + K_ij (x_r − x̂): Û is U_r shrunk by its margin,
  // and U_r is the box the grid controller's applied input stays in (its "actuator", SPEC §15).
  const Box reduced_inputs = interface_input_box(problem, reduced.model, record.relation);
  s.grid_problem.input_space = grid_input_box(problem, reduced_inputs);
  if (problem.interface.feedback != FeedbackMode::none) s.grid_problem.interface.actuator = reduced_inputs;
  s.reduction = std::move(record);
  s.seconds.similarity = since(ts);
  if (options.progress)
    std::fprintf(stderr, "mlsr: reduction (%s, r = %d): ε_r = %.6g, δ_r = %.3g, %d SDPs, %.2f s\n",
                 reduced.model.method.c_str(), reduced.model.reduced_dim(), s.reduction->relation.epsilon,
                 s.reduction->relation.delta, s.reduction->relation.sdp_solves, s.seconds.similarity);
}

// The abstraction of s.choice.method (errors name the method) and its figures (this rank's
// slab when distributed: reduce_abstraction_figures sums or maximises them over the ranks).
void build_chosen_abstraction(Synthesis& s, std::int64_t limit) {
  const Problem& gp = s.grid_problem;
  const double tolerance = gp.truncation_tolerance;
  try {
    switch (s.choice.method) {
      case AbstractionMethod::separable:
        s.abstraction = build_separable_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab, s.choice.separable);
        break;
      case AbstractionMethod::block:
        s.abstraction = build_block_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab);
        break;
      case AbstractionMethod::snapped:
        s.abstraction = build_snapped_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab);
        break;
      default:
        s.abstraction = build_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab);
    }
    record_abstraction_figures(s);
  } catch (const Error& e) {
    throw Error(gp.source_path + ": abstraction.method = \"" + abstraction_method_name(s.choice.method) +
                    "\": " + e.what(),
                e.kind());
  }
}

// The figures of the whole abstraction: the maxima and the sum over the slabs.
void reduce_abstraction_figures(Synthesis& s, Communicator* comm) {
  if (comm) {
    double maxima[2] = {s.max_truncated_mass, s.max_truncation_bound};
    comm->max(maxima, 2);
    s.max_truncated_mass = maxima[0];
    s.max_truncation_bound = maxima[1];
    // Each rank stores its slab's rows (exact, snapped); the separable factors and the block
    // rows are whole on every rank.
    if (s.choice.method != AbstractionMethod::separable && s.choice.method != AbstractionMethod::block)
      comm->sum(&s.stored_entries, 1);
  }
}

}  // namespace

Synthesis prepare_synthesis(const Problem& problem, const SynthesisOptions& options) {
  const auto start = Clock::now();
  Synthesis s;
  s.problem = problem;
  GridSetup setup = grid_setup(problem);
  s.grid_problem = std::move(setup.grid_problem);
  s.model = std::move(setup.model);
  s.grid = std::move(setup.grid);
  const Problem& gp = s.grid_problem;

  auto t = Clock::now();
  s.dfa = problem_dfa(gp);
  s.seconds.dfa = since(t);

  // The abstraction first: a refused method or size is reported before the ε-labels' work.
  t = Clock::now();
  const std::int64_t limit = memory_limit(options);
  Communicator* comm = options.communicator;
  choose_method(s, limit, comm);
  if (setup.reduced) quantify_reduction_stage(s, problem, *setup.reduced, options);
  s.inputs = make_input_points(gp.input_space, gp.input_points);
  // The DP's own arrays come on top of the abstraction; refuse before anything large is
  // allocated (with bounds of the fast modes' buffers; again below with the built
  // abstraction's own sizes, and in synthesize_layers for the layers and settings used).
  check_dp_memory(s, dp_memory_input(s, gp.num_layers(), options, false), limit);
  build_chosen_abstraction(s, limit);
  check_dp_memory(s, dp_memory_input(s, gp.num_layers(), options, true), limit);
  reduce_abstraction_figures(s, comm);
  s.seconds.abstraction = since(t);
  if (options.progress)
    std::fprintf(stderr, "mlsr: abstraction (%s): %lld cells × %d inputs, %lld stored entries, %.2f s\n",
                 s.choice.reason.c_str(), static_cast<long long>(s.grid.num_cells), static_cast<int>(s.inputs.rows()),
                 static_cast<long long>(s.stored_entries), s.seconds.abstraction);

  s.seconds.preparation = s.seconds.total = since(start);
  return s;
}

namespace {

// The outputs C x̂ of the cell centres whose ε-labels this process computes (all cells, or
// the slab's when distributed).
Eigen::MatrixXd labelled_outputs(const Synthesis& s) {
  const CellRange rows = s.slab.value_or(CellRange{0, s.grid.num_cells});
  Eigen::MatrixXd centers(rows.size(), s.grid.dim());
  for (std::int64_t cell = rows.first; cell < rows.end; ++cell) centers.row(cell - rows.first) = s.grid.center(cell).transpose();
  return centers * s.model.C.transpose();
}

// s.delta: the similarity's δ, or the problem's override (with a warning wherever it is below
// the computed one); with a reduction plus δ_r (union bound), the grid layers' own δ kept.
void set_delta(Synthesis& s) {
  const Problem& gp = s.grid_problem;
  s.delta = s.similarity.delta;
  if (gp.delta_override) {
    s.delta = *gp.delta_override;
    s.delta_overridden = true;
    for (int i = 0; i < gp.num_layers(); ++i)
      for (int j = 0; j < gp.num_layers(); ++j)
        if (s.delta(i, j) < s.similarity.delta(i, j) - 1e-12) {
          char m[256];
          std::snprintf(m, sizeof m,
                        "similarity.delta[%d][%d] = %.6g overrides the computed δ = %.6g: the bound is then "
                        "only as valid as the override",
                        i + 1, j + 1, s.delta(i, j), s.similarity.delta(i, j));
          s.warnings.emplace_back(m);
        }
  }
  if (s.reduction) {
    // The relation's box of x_r was enlarged by this set (ellipsoid or box): the layers must use it.
    if (!same_error_set(layer_error_set(s.similarity), s.reduction->cover_set))
      throw Error(s.problem.source_path + ": the grid layers' relation set differs from the one the reduction was "
                  "quantified with; expected [similarity] D or box fixed (or the same layer 1)", ErrorKind::internal);
    // Per-step failure δ_ij + δ_r (union bound); the grid layers' own δ is kept for the verifier.
    s.reduction->grid_delta = s.delta;
    s.delta = composed_delta(s.delta, &s.reduction->relation);
  }
}

// The DP's settings for this problem and these options; warns where a sweep asked for does
// not apply, and turns the optional policy steps off when only they do not fit in memory.
RobustDpSettings dp_settings(Synthesis& s, const SynthesisOptions& options) {
  const Problem& gp = s.grid_problem;
  RobustDpSettings dp;
  dp.tolerance = gp.synthesis_tolerance;
  dp.max_iterations = options.max_iterations > 0 ? options.max_iterations : gp.max_iterations;
  dp.progress = options.progress;
  // Gauss–Seidel is the exact mode's sweep; the fast modes sweep by input (Jacobi).
  dp.gauss_seidel = gp.gauss_seidel && s.choice.method == AbstractionMethod::exact;
  if (gp.gauss_seidel && !dp.gauss_seidel)
    s.warnings.push_back(std::string("sweep = \"gauss-seidel\" applies to the exact abstraction only; the ") +
                         abstraction_method_name(s.choice.method) + " mode (" +
                         (gp.abstraction_method == AbstractionMethod::automatic
                              ? std::string("chosen by abstraction.method = \"auto\"")
                              : "abstraction.method = \"" + std::string(abstraction_method_name(s.choice.method)) + "\"") +
                         ") runs Jacobi sweeps");
  dp.extrapolate = options.extrapolate;
  dp.force_policy_evaluation = options.force_policy_evaluation;
  dp.upper_bound = options.upper_bound;
  dp.policy_steps = options.policy_steps;
  dp.row_cells = slab_row_cells(s.grid.cells);  // the reproducible sums of policy steps (whole axis-0 rows)
  // The memory of this DP (the layers may differ from those of prepare_synthesis). The
  // policy steps are optional: when only their GMRES basis does not fit they are turned
  // off (value iteration and extrapolation alone: more sweeps, the same certificate).
  const std::int64_t limit = memory_limit(options);
  const DpMemoryInput in = dp_memory_input(s, gp.num_layers(), options, true);
  check_dp_memory(s, in, limit);
  const DpMemory m = dp_memory(in);
  double over = dp.policy_steps && m.total() > static_cast<double>(limit) ? 1.0 : 0.0;
  // Every rank must take the same decision (the steps' sums are collective).
  if (options.communicator) options.communicator->max(&over, 1);
  if (over > 0.0) {
    dp.policy_steps = false;
    s.warnings.push_back("policy steps are off: with them the dynamic program needs about " + describe_dp_memory(m) +
                         (s.slab ? " in this process" : "") + ", above the memory limit of " + format_bytes(limit) +
                         (s.slab ? " in at least one process" : "") + "; value iteration runs without them (" +
                         format_bytes(static_cast<std::int64_t>(m.without_policy_steps())) +
                         "; more sweeps, the same certified bound); " + memory_limit_option(m.total()) +
                         " would allow them");
  }
  return dp;
}

// How far below the bound the bound within the horizon may stop (synth/dp/horizon_bound.hpp): the
// verifier's intervals are ~10⁻² wide, so 10⁻⁴ is invisible there and saves most of the sweeps of
// a slowly converging policy (carpark2d_200: 988 sweeps at 10⁻⁶, 695 at 10⁻⁴, both with the 64 of the tail).
double horizon_margin(const Problem& gp) { return std::max(gp.synthesis_tolerance, 1e-4); }

// The DP (distributed over the slabs, or in one process), then the progress optimisation of
// the final synthesis (docs/solver.md, "Steps to acceptance"; the layer search's candidates,
// without the interval check, compare the bounds alone).
void solve_layers_dp(Synthesis& s, const RobustDpSettings& dp, const SynthesisOptions& options) {
  const Problem& gp = s.grid_problem;
  // The final synthesis (not a layer search's candidate) also states the stored policy's bound
  // within the verifier's horizon, after the policy is final (progress optimisation included).
  const bool final_synthesis = options.upper_bound;
  const std::int64_t horizon = final_synthesis && gp.verify.horizon_bound ? gp.verify.horizon : 0;
  s.horizon = HorizonBound{};
  if (s.slab) {
    run_distributed_dp(s, dp, *options.communicator, horizon, horizon_margin(gp));
  } else {
    s.dp = solve_robust_dp(s, s.layers, dp);
  }
  s.progress = ProgressSummary{};
  if (gp.progress_slack > 0.0 && final_synthesis && s.dp.num_cells > 0) {
    if (s.slab)
      s.warnings.push_back("synthesis.progress_slack is not applied in a distributed run (mpirun): the stored policy is "
                           "the bound's own; run the synthesis in one process for the progress optimisation");
    else
      apply_progress_optimisation(s, dp, gp.progress_slack);
  }
  if (horizon > 0 && !s.slab && s.dp.num_cells > 0) s.horizon = horizon_bound(dp_model_of(s), s.layers, s.dp, dp, horizon, horizon_margin(gp));
  if (!s.dp.converged)
    s.warnings.push_back("value iteration stopped at max_iterations = " + std::to_string(dp.max_iterations) +
                         " (residual " + std::to_string(s.dp.residual) + "); the bound is valid but may be loose");
}

}  // namespace

void synthesize_layers(Synthesis& s, const std::vector<LayerSpec>& layers, const SynthesisOptions& options,
                       const LayerSimilarity* similarity) {
  const auto start = Clock::now();
  s.problem.layers = layers;
  s.grid_problem.layers = layers;
  const Problem& gp = s.grid_problem;
  s.successors.clear();
  s.warnings.clear();
  s.delta_overridden = false;
  s.seconds.labels = s.seconds.similarity = s.seconds.dp = 0.0;
  auto t = Clock::now();
  // Distributed: the ε-labels of this rank's slab only (cell_rows).
  const Eigen::MatrixXd outputs = labelled_outputs(s);
  if (s.reduction && !gp.layers.empty() && gp.layers.front().epsilon > s.reduction->cover_epsilon)
    throw Error(s.problem.source_path + ": key 'reduction.cover_epsilon': the relation covers grid layers up to ε = " +
                std::to_string(s.reduction->cover_epsilon) + ", below layer 1's epsilon = " +
                std::to_string(gp.layers.front().epsilon) + "; expected cover_epsilon ≥ layer 1's epsilon");
  s.seconds.labels = since(t);
  t = Clock::now();
  if (similarity) {
    if (similarity != &s.similarity) s.similarity = *similarity;
  } else {
    s.similarity = quantify_layers(similarity_input(gp, s.model, s.grid, s.choice.method));
  }
  s.seconds.similarity = since(t);

  t = Clock::now();
  // The relation's output set C(ε_i S) (a ball of radius ε_i for the ellipsoid; SPEC §15),
  // composed with R_r's with a reduction (ε_i + ε_r for two ellipsoids; SPEC §12).
  const ErrorSet label_set = s.similarity.shape == RelationShape::box ? ErrorSet::box_set(s.similarity.box)
                                                                      : ErrorSet::ellipsoid(Eigen::MatrixXd());
  for (const auto& layer : gp.layers)
    s.successors.push_back(epsilon_successors(
        s.dfa, outputs,
        composed_output_set(output_set(label_set, s.model.C, layer.epsilon),
                            s.reduction ? &s.reduction->relation : nullptr, s.reduction ? s.reduction->model.C : s.model.C),
        gp.regions));
  s.layers = make_layer_structure(gp, s.model, s.grid, s.dfa);
  s.seconds.labels += since(t);
  s.warnings = s.similarity.warnings;
  set_delta(s);

  t = Clock::now();
  const RobustDpSettings dp = dp_settings(s, options);
  solve_layers_dp(s, dp, options);
  s.seconds.dp = since(t);
  s.seconds.total = s.seconds.preparation + since(start);
}

Synthesis synthesize(const Problem& problem, const SynthesisOptions& options) {
  if (problem.layers.empty())
    throw Error(problem.source_path + ": the problem has no [[layers]] ([layers_auto] chooses them: run the layer "
                "search, synth/search/layer_search.hpp, or `mlsr tune`)");
  Synthesis s = prepare_synthesis(problem, options);
  // With a reduction the grid layers' similarity was quantified in the preparation (it
  // fixes Û); it is that of these same layers.
  synthesize_layers(s, problem.layers, options, s.reduction ? &s.similarity : nullptr);
  return s;
}

namespace {

// The model, the grid and the abstraction method of the table.
void record_model_and_grid(PolicyTable& t, const Synthesis& s) {
  const Problem& p = s.problem;
  t.mlsr_version = version_string;
  t.problem_text = p.source_text;
  t.problem_name = p.name;
  t.A = s.model.A;
  t.B = s.model.B;
  t.C = s.model.C;
  t.Bw = s.model.Bw;
  t.offset = s.model.offset;
  t.noise_std = s.model.noise_std;
  t.frame = s.model.frame;
  t.state_lower = s.grid_problem.state_space.lower;
  t.state_upper = s.grid_problem.state_space.upper;
  t.grid_lower = s.grid.lower;
  t.grid_upper = s.grid.upper;
  t.widths = s.grid.widths;
  t.cells.assign(s.grid.cells.begin(), s.grid.cells.end());
  t.inside = s.grid.inside;
  t.centers = s.grid.centers();
  t.inputs = s.inputs;
  t.abstraction_method = abstraction_method_name(s.choice.method);
  t.separable_threshold = separable_threshold_name(s.choice.separable);
  if (s.choice.method == AbstractionMethod::block) t.abstraction_blocks = blocks_text(s.block().blocks);
}

// The DFA, the layers, their relation (D, shape, box, the interface's K_ij) and δ, r, λ, F.
void record_layers(PolicyTable& t, const Synthesis& s) {
  const Problem& p = s.problem;
  t.dfa = s.dfa;
  t.regions = p.regions;
  const int L = p.num_layers();
  t.epsilon.resize(L);
  for (int i = 0; i < L; ++i) t.epsilon(i) = p.layers[static_cast<size_t>(i)].epsilon;
  t.D = s.similarity.D;
  t.shape = s.similarity.shape;
  t.box = s.similarity.box;
  if (!s.similarity.K.empty()) {  // the interface (SPEC §15); U = [inputs], Û inside U − margin
    for (int i = 0; i < L; ++i)
      for (int j = 0; j < L; ++j) t.K.push_back(s.similarity.K[static_cast<size_t>(i)][static_cast<size_t>(j)]);
    // The grid problem's: with a reduction its actuator box is U_r (u_r = û + K (x_r − x̂) ∈ U_r).
    t.input_margin = s.grid_problem.interface.margin;
    t.input_lower = s.grid_problem.interface.actuator.lower;
    t.input_upper = s.grid_problem.interface.actuator.upper;
  }
  t.delta = s.delta;
  t.r = s.similarity.r;
  t.lambda = s.similarity.lambda;
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) t.F.push_back(s.similarity.F[static_cast<size_t>(i)][static_cast<size_t>(j)]);
  for (int i = 0; i < L; ++i) {
    t.cover.insert(t.cover.end(), s.layers.cell_present[static_cast<size_t>(i)].begin(), s.layers.cell_present[static_cast<size_t>(i)].end());
    t.state_present.insert(t.state_present.end(), s.layers.state_present[static_cast<size_t>(i)].begin(), s.layers.state_present[static_cast<size_t>(i)].end());
  }
}

// The DP's values, choices and solver figures (and the progress optimisation's).
void record_dp(PolicyTable& t, const Synthesis& s) {
  const Problem& p = s.problem;
  t.optimised_switching = p.switching_mode == SwitchingMode::optimal;
  t.value = s.dp.value;
  t.input = s.dp.input;
  t.next_layer = s.dp.next_layer;
  t.iterations = s.dp.iterations;
  t.converged = s.dp.converged;
  t.residual = s.dp.residual;
  t.evaluation_iterations = s.dp.evaluation_iterations;
  t.evaluation_converged = s.dp.evaluation_converged;
  t.evaluation_residual = s.dp.evaluation_residual;
  t.certified = s.dp.certified;
  t.extrapolations_accepted = s.dp.extrapolations_accepted;
  t.extrapolations_rejected = s.dp.extrapolations_rejected;
  t.gap = s.dp.upper_certified ? s.dp.gap : -1.0;
  t.upper_iterations = s.dp.upper_iterations;
  t.policy_steps_accepted = s.dp.policy_steps_accepted;
  t.policy_steps_rejected = s.dp.policy_steps_rejected;
  t.policy_sweeps = s.dp.policy_sweeps;
  if (s.progress.applied) {
    t.progress_slack = s.progress.slack;
    t.progress_drop = std::max(0.0, s.progress.drop);
    t.progress_sweeps = s.progress.sweeps;
    t.progress_evaluation_sweeps = s.progress.evaluation_sweeps;
    t.expected_steps = s.progress.expected_steps;
  }
  if (s.horizon.horizon > 0) {
    t.horizon = s.horizon.horizon;
    t.horizon_sweeps = s.horizon.sweeps;
    t.horizon_value = s.horizon.value;
  }
}

// The per-cell initial bounds (initial_decision), and with the progress optimisation the
// largest drop of an initial bound against the unrestricted bound's.
void record_initial_bounds(PolicyTable& t, const Synthesis& s) {
  const std::int64_t N = s.grid.num_cells;
  t.initial_lower_bound.assign(static_cast<size_t>(N), 0.0);
  t.initial_layer.assign(static_cast<size_t>(N), -1);
  t.initial_dfa_state.assign(static_cast<size_t>(N), -1);
  if (t.horizon > 0) t.initial_horizon_bound.assign(static_cast<size_t>(N), 0.0);
  for (std::int64_t cell = 0; cell < N; ++cell) {
    if (!s.grid.inside[static_cast<size_t>(cell)]) continue;
    const InitialDecision d = initial_decision(t, t.cell_point(cell));
    t.initial_lower_bound[static_cast<size_t>(cell)] = d.lower_bound;
    if (t.horizon > 0) t.initial_horizon_bound[static_cast<size_t>(cell)] = d.horizon_bound;
    t.initial_layer[static_cast<size_t>(cell)] = d.layer;
    t.initial_dfa_state[static_cast<size_t>(cell)] = d.dfa_state;
  }
  if (s.progress.applied) {  // the drop of the headline: the unrestricted bound's initial bounds against these
    PolicyTable unrestricted = t;
    unrestricted.value = s.progress.bound_value;
    for (std::int64_t cell = 0; cell < N; ++cell)
      if (s.grid.inside[static_cast<size_t>(cell)])
        t.progress_initial_drop = std::max(t.progress_initial_drop, initial_decision(unrestricted, unrestricted.cell_point(cell)).lower_bound -
                                                                        t.initial_lower_bound[static_cast<size_t>(cell)]);
  }
}

}  // namespace

PolicyTable make_policy_table(const Synthesis& s) {
  PolicyTable t;
  const Problem& p = s.problem;
  record_model_and_grid(t, s);
  record_layers(t, s);
  record_dp(t, s);
  t.truncation_tolerance = p.truncation_tolerance;
  t.max_truncated_mass = s.max_truncated_mass;
  t.max_truncation_bound = s.max_truncation_bound;
  t.synthesis_seconds = s.seconds.total;
  t.reduction = s.reduction;
  t.verify = p.verify;
  t.initial_state = p.initial_state;
  t.threshold = p.threshold;

  record_initial_bounds(t, s);
  return t;
}

}  // namespace mlsr
