// The problem's setup for the pipeline (synthesis.hpp): the DFA, the abstraction method, the
// similarity input, the reduced model and the grid, the reduction's relation and input boxes.
#include "synth/pipeline/synthesis.hpp"

#include <algorithm>
#include <sstream>

#include "common/core/error.hpp"
#include "common/core/memory.hpp"

namespace mlsr {

Dfa problem_dfa(const Problem& problem) {
  try {
    return build_dfa(problem.formula, problem.atom_names());
  } catch (const Error& e) {
    throw Error(problem.source_path + ": key 'spec.formula': " + e.what(), e.kind());
  }
}

AbstractionChoice problem_abstraction_choice(const Problem& problem, const LinearModel& model, const Grid& grid,
                                             const Dfa& dfa, std::int64_t memory_limit_bytes, int threads) {
  const int active = dfa.num_active();
  // The points themselves: the separable estimate counts the inputs that share stages.
  const Eigen::MatrixXd inputs = make_input_points(problem.input_space, problem.input_points);
  std::vector<std::uint8_t> live;  // the block estimate's (only where the block mode may apply)
  if (grid.dim() >= 2 && model_blocks(model).size() >= 2) live = live_cells(problem.regions, model, grid, dfa, threads);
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
  const ErrorSet& relation_set = relation.set;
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

}  // namespace mlsr
