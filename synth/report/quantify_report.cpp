#include "synth/report/quantify_report.hpp"

#include <chrono>

#include "common/core/error.hpp"
#include "common/files/json_values.hpp"
#include "synth/pipeline/relation_choice.hpp"

namespace mlsr {

QuantifySetup quantify_setup(const Problem& full_problem) {
  QuantifySetup s;
  if (full_problem.reduction) s.reduced = reduced_setup(full_problem);
  // The grid layers are quantified on the grid's model (M_r with a reduction).
  s.grid_problem = s.reduced ? s.reduced->grid_problem : full_problem;
  s.model = grid_linear_model(s.grid_problem, s.reduced.has_value());
  s.grid = make_grid(s.grid_problem, s.model);
  s.choice = problem_abstraction_choice(s.grid_problem, s.model, s.grid, problem_dfa(s.grid_problem));
  if (relation_is_auto(s.grid_problem))  // "auto": the relation the synthesis would choose
    s.grid_problem = with_relation(s.grid_problem, choose_relation(s.grid_problem, s.model, s.grid, s.choice.method).winner());
  s.input = similarity_input(s.grid_problem, s.model, s.grid, s.choice.method);
  return s;
}

QuantifyReport quantify_report(const Problem& full_problem, const QuantifySetup& setup,
                               std::optional<double> reduction_budget) {
  if (setup.grid_problem.layers_auto)
    throw Error(setup.grid_problem.source_path + ": the problem has [layers_auto], no layers to quantify yet; run "
                "`mlsr tune` and quantify the file it writes, or use --sweep");
  QuantifyReport r;
  r.name = full_problem.name;
  r.D_given = full_problem.D.has_value();
  r.box_given = full_problem.similarity_box.has_value();
  r.epsilon = setup.input.epsilon;
  r.frame = setup.model.frame;
  r.margin = setup.input.margin;
  const auto start = std::chrono::steady_clock::now();
  r.layers = quantify_layers(setup.input);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (setup.reduced)
    r.reduction = ReductionReport{setup.reduced->model,
                                  quantify_and_compose(full_problem, *setup.reduced, setup.model, r.layers,
                                                       setup.input.epsilon, reduction_budget),
                                  full_problem.interface.feedback != FeedbackMode::none};
  return r;
}

Eigen::MatrixXd QuantifyReport::state_frame_D() const {
  if (layers.set.shape == RelationShape::box) return {};
  return frame * layers.set.D * frame.transpose();
}

namespace {

nlohmann::json output_set_json(const OutputSet& o) {
  if (!o.is_box) return o.radius;
  return values_of(o.radii);
}

nlohmann::json reduction_json(const ReductionReport& r) {
  const ReducedRelation& rel = r.q.relation;
  nlohmann::json red;
  red["method"] = r.model.method;
  red["shape"] = relation_shape_name(rel.set.shape);
  red["epsilon"] = rel.epsilon;
  red["delta"] = rel.delta;
  red["lambda"] = rel.lambda;
  if (rel.set.shape == RelationShape::box) {
    red["D"] = nullptr;
    red["box"] = values_of(rel.set.box);
  } else {
    red["D"] = to_json_finite(rel.set.D);
  }
  red["K"] = to_json_finite(rel.K);
  red["Q"] = to_json_finite(r.model.Q);
  red["P"] = to_json_finite(r.model.P);
  red["c"] = values_of(r.model.c);
  red["truncation_radius"] = rel.truncation_radius;
  red["truncated_rank"] = rel.truncation_basis.cols();
  red["vertices"] = rel.set.shape == RelationShape::box ? nlohmann::json(nullptr) : nlohmann::json(1L << rel.generators.cols());
  red["sdp_solves"] = rel.sdp_solves;
  red["interface_input_lower"] = values_of(r.q.interface_inputs.lower);
  red["interface_input_upper"] = values_of(r.q.interface_inputs.upper);
  if (r.grid_interface) {
    red["grid_input_lower"] = values_of(r.q.grid_inputs.lower);
    red["grid_input_upper"] = values_of(r.q.grid_inputs.upper);
  }
  red["composed_delta"] = to_json_finite(r.q.composed_delta);
  nlohmann::json outputs = nlohmann::json::array();
  for (const OutputSet& o : r.q.composed_outputs) outputs.push_back(output_set_json(o));
  red["composed_output"] = outputs;
  red["seconds"] = r.q.seconds;
  return red;
}

// Per pair of layers (row = from-layer), the state-frame form M Rᵀ of each grid-frame matrix.
nlohmann::json pair_matrices_json(const std::vector<std::vector<Eigen::MatrixXd>>& m, const Eigen::MatrixXd& R) {
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& from : m) {
    nlohmann::json row = nlohmann::json::array();
    for (const Eigen::MatrixXd& to : from) row.push_back(to_json_finite(to * R.transpose()));
    rows.push_back(row);
  }
  return rows;
}

}  // namespace

nlohmann::json to_json(const QuantifyReport& r) {
  const LayerSimilarity& s = r.layers;
  nlohmann::json j;
  j["epsilon"] = r.epsilon;
  j["shape"] = relation_shape_name(s.set.shape);
  if (s.set.shape == RelationShape::box) {
    j["D"] = nullptr;
    j["box"] = values_of(s.set.box);
    // The box is axis-aligned in the grid frame, which is the state frame whenever a box is given.
    j["box_frame"] = r.frame.isIdentity(0.0) ? "state" : "grid";
  } else {
    j["D"] = to_json_finite(r.state_frame_D());
  }
  j["delta"] = to_json_finite(s.delta);
  j["r"] = to_json_finite(s.r);
  j["lambda"] = to_json_finite(s.lambda);
  j["F"] = pair_matrices_json(s.F, r.frame);
  if (!s.K.empty()) {  // the interface gains, state frame (u = û + K (x − x̂))
    j["K"] = pair_matrices_json(s.K, r.frame);
    j["margin"] = values_of(r.margin);
  }
  j["D_given"] = r.D_given;
  j["warnings"] = s.warnings;
  j["seconds"] = r.seconds;
  if (r.reduction) j["reduction"] = reduction_json(*r.reduction);
  return j;
}

}  // namespace mlsr
