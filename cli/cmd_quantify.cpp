// `mlsr quantify PROBLEM [--json]`: D, δ_ij, r_ij, λ_ij, F_ij for the problem's
// layers (SPEC §5, §11). With --sweep: the single-layer trade-off δ(ε) over a
// range of ε (JSON or CSV with columns epsilon, delta, r, lambda). With
// --inverse-delta: the smallest ε_j reaching a target δ from layer --from-layer.
// D and F are reported in the problem's state frame (D_x = R D_z Rᵀ,
// F_x = F_z Rᵀ with R the grid frame), so D can be pasted into the problem file.
// With --json the only thing on stdout is one JSON object; warnings go to stderr.
#include <chrono>
#include <cstdio>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/reduction_composition.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr::cli {

namespace {

nlohmann::json matrix_json(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      if (std::isfinite(m(i, j)))
        row.push_back(m(i, j));
      else
        row.push_back(nullptr);  // r of an infeasible pair
    }
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json number_or_null(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

struct Options {
  std::string problem;
  bool json = false;
  bool sweep = false;
  std::optional<double> sweep_min, sweep_max;
  int sweep_points = 20;
  bool csv = false;
  std::optional<double> inverse_delta;
  int from_layer = 1;
  std::optional<double> reduction_budget;
};

// With a [reduction]: the reduced-order relation next to the grid layers (SPEC §12), quantified
// and composed by the library (synth/pipeline/reduction_composition.hpp).
struct ReductionReport {
  const ReducedModel* model = nullptr;
  ReductionQuantification q;
  bool grid_interface = false;  // the grid layers have an interface: Û is U_r less its margin
};

nlohmann::json output_set_json(const OutputSet& o) {
  if (!o.is_box) return o.radius;
  return std::vector<double>(o.radii.data(), o.radii.data() + o.radii.size());
}

std::string output_set_text(const OutputSet& o) {
  std::ostringstream s;
  s << std::setprecision(6);
  if (!o.is_box) {
    s << o.radius;
  } else {
    s << "box(";
    for (Eigen::Index k = 0; k < o.radii.size(); ++k) s << (k ? ", " : "") << o.radii(k);
    s << ")";
  }
  return s.str();
}

void add_reduction_json(nlohmann::json& j, const ReductionReport& r) {
  const ReducedRelation& rel = r.q.relation;
  nlohmann::json red;
  red["method"] = r.model->method;
  red["shape"] = relation_shape_name(rel.shape);
  red["epsilon"] = rel.epsilon;
  red["delta"] = rel.delta;
  red["lambda"] = rel.lambda;
  if (rel.shape == RelationShape::box) {
    red["D"] = nullptr;
    red["box"] = std::vector<double>(rel.box.data(), rel.box.data() + rel.box.size());
  } else {
    red["D"] = matrix_json(rel.D);
  }
  red["K"] = matrix_json(rel.K);
  red["Q"] = matrix_json(r.model->Q);
  red["P"] = matrix_json(r.model->P);
  red["c"] = std::vector<double>(r.model->c.data(), r.model->c.data() + r.model->c.size());
  red["truncation_radius"] = rel.truncation_radius;
  red["truncated_rank"] = rel.truncation_basis.cols();
  red["vertices"] = rel.shape == RelationShape::box ? nlohmann::json(nullptr) : nlohmann::json(1L << rel.generators.cols());
  red["sdp_solves"] = rel.sdp_solves;
  const Box& U = r.q.interface_inputs;
  red["interface_input_lower"] = std::vector<double>(U.lower.data(), U.lower.data() + U.lower.size());
  red["interface_input_upper"] = std::vector<double>(U.upper.data(), U.upper.data() + U.upper.size());
  if (r.grid_interface) {
    const Box& G = r.q.grid_inputs;
    red["grid_input_lower"] = std::vector<double>(G.lower.data(), G.lower.data() + G.lower.size());
    red["grid_input_upper"] = std::vector<double>(G.upper.data(), G.upper.data() + G.upper.size());
  }
  red["composed_delta"] = matrix_json(r.q.composed_delta);
  nlohmann::json outputs = nlohmann::json::array();
  for (const OutputSet& o : r.q.composed_outputs) outputs.push_back(output_set_json(o));
  red["composed_output"] = outputs;
  red["seconds"] = r.q.seconds;
  j["reduction"] = red;
}

void print_reduction(std::ostringstream& out, const ReductionReport& r) {
  const ReducedRelation& rel = r.q.relation;
  const Eigen::Index L = r.q.composed_delta.rows();
  out << "reduction (" << r.model->method << ", r = " << r.model->reduced_dim() << " of n = " << r.model->full_dim()
      << ", " << relation_shape_name(rel.shape) << "): epsilon_r = " << rel.epsilon << ", delta_r = " << rel.delta
      << " (truncation radius " << rel.truncation_radius << " on " << rel.truncation_basis.cols()
      << " Gaussian directions, ";
  if (rel.shape == RelationShape::box) out << rel.generators.cols() << " generators";
  else out << (1L << rel.generators.cols()) << " vertices";
  out << ", " << rel.sdp_solves << " SDPs, " << r.q.seconds << " s)\nP =\n" << r.model->P << "\nc = "
      << r.model->c.transpose() << "\nQ = " << r.model->Q << "\nK_r = " << rel.K;
  if (rel.shape == RelationShape::box) out << "\nw_r (|e_k| <= epsilon_r w_k) = " << rel.box.transpose();
  else out << "\nD_r =\n" << rel.D;
  out << "\nU_r (inputs of the grid, U shrunk by the interface) = [" << r.q.interface_inputs.lower.transpose()
      << "] .. [" << r.q.interface_inputs.upper.transpose() << "]\n";
  if (r.grid_interface)
    out << "U-hat (the grid's abstract inputs: U_r less the grid interface's margin) = [" << r.q.grid_inputs.lower.transpose()
        << "] .. [" << r.q.grid_inputs.upper.transpose() << "]\n";
  out << "composed (output set of layer i with R_r's, per-step failure delta_ij + delta_r):\n  output radius:";
  for (const OutputSet& o : r.q.composed_outputs) out << " " << output_set_text(o);
  out << "\n  delta (row = from-layer):\n";
  for (Eigen::Index i = 0; i < L; ++i) {
    for (Eigen::Index k = 0; k < L; ++k) out << std::setw(14) << r.q.composed_delta(i, k);
    out << "\n";
  }
}

void run_layers(const Options& options, const Problem& problem, const LinearModel& model,
                const SimilarityInput& input, const std::optional<ReducedSetup>& reduced) {
  const auto start = std::chrono::steady_clock::now();
  const LayerSimilarity result = quantify_layers(input);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::optional<ReductionReport> reduction;
  if (reduced)
    reduction = ReductionReport{&reduced->model,
                                quantify_and_compose(problem, *reduced, model, result, input.epsilon, options.reduction_budget),
                                problem.interface.feedback != FeedbackMode::none};
  for (const std::string& warning : result.warnings) std::cerr << "mlsr: warning: " << warning << "\n";
  const Eigen::MatrixXd& R = model.frame;
  const bool box = result.shape == RelationShape::box;
  // The box is axis-aligned in the grid frame, which is the state frame whenever a box is given.
  const Eigen::MatrixXd D_state = box ? Eigen::MatrixXd() : Eigen::MatrixXd(R * result.D * R.transpose());
  const int L = problem.num_layers();
  if (options.json) {
    nlohmann::json j;
    j["epsilon"] = input.epsilon;
    j["shape"] = relation_shape_name(result.shape);
    if (box) {
      j["D"] = nullptr;
      j["box"] = std::vector<double>(result.box.data(), result.box.data() + result.box.size());
      j["box_frame"] = R.isIdentity(0.0) ? "state" : "grid";
    } else {
      j["D"] = matrix_json(D_state);
    }
    j["delta"] = matrix_json(result.delta);
    j["r"] = matrix_json(result.r);
    j["lambda"] = matrix_json(result.lambda);
    nlohmann::json F = nlohmann::json::array();
    for (int i = 0; i < L; ++i) {
      nlohmann::json row = nlohmann::json::array();
      for (int k = 0; k < L; ++k) row.push_back(matrix_json(result.F[i][k] * R.transpose()));
      F.push_back(row);
    }
    j["F"] = F;
    if (!result.K.empty()) {  // the interface gains, state frame (u = û + K (x − x̂))
      nlohmann::json K = nlohmann::json::array();
      for (int i = 0; i < L; ++i) {
        nlohmann::json row = nlohmann::json::array();
        for (int k = 0; k < L; ++k) row.push_back(matrix_json(result.K[i][k] * R.transpose()));
        K.push_back(row);
      }
      j["K"] = K;
      j["margin"] = std::vector<double>(input.margin.data(), input.margin.data() + input.margin.size());
    }
    j["D_given"] = problem.D.has_value();
    j["warnings"] = result.warnings;
    j["seconds"] = seconds;
    if (reduction) add_reduction_json(j, *reduction);
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::ostringstream out;
  out << std::setprecision(6);
  out << problem.name << ": " << L << " layer(s), epsilon =";
  for (double e : input.epsilon) out << " " << e;
  if (box)
    out << "\nrelation: box |x - x^|_k <= epsilon w_k, w (" << (problem.similarity_box ? "given" : "computed, docs/similarity.md")
        << ", " << (R.isIdentity(0.0) ? "state" : "grid") << " frame) = " << result.box.transpose() << "\n";
  else
    out << "\nrelation: ellipsoid\nD (" << (problem.D ? "given" : "computed from layer 1") << ", state frame) =\n"
        << D_state << "\n";
  auto table = [&](const char* title, const Eigen::MatrixXd& m) {
    out << title << " (row = from-layer, column = to-layer):\n";
    for (int i = 0; i < L; ++i) {
      for (int k = 0; k < L; ++k) out << std::setw(14) << m(i, k);
      out << "\n";
    }
  };
  table("delta", result.delta);
  table("r", result.r);
  table("lambda", result.lambda);
  out << "(" << seconds << " s)\n";
  if (reduction) print_reduction(out, *reduction);
  std::cout << out.str();
}

void run_sweep(const Options& options, const Problem& problem, const SimilarityInput& input) {
  double smallest = input.epsilon.back(), largest = input.epsilon.front();
  const double minimum = options.sweep_min.value_or(0.5 * smallest);
  const double maximum = options.sweep_max.value_or(2.0 * largest);
  const std::vector<double> epsilons = sweep_epsilons(minimum, maximum, options.sweep_points);
  const std::vector<SweepPoint> points = sweep_self_pair(input, epsilons);
  if (options.csv) {
    std::ostringstream out;
    out << std::setprecision(10) << "epsilon,delta,r,lambda\n";
    for (const SweepPoint& p : points)
      out << p.epsilon << "," << p.delta << "," << (p.feasible ? p.r : std::numeric_limits<double>::infinity())
          << "," << p.lambda << "\n";
    std::cout << out.str();
    return;
  }
  nlohmann::json j;
  j["name"] = problem.name;
  j["D_given"] = problem.D.has_value();
  nlohmann::json e = nlohmann::json::array(), d = nlohmann::json::array(), r = nlohmann::json::array(),
                 l = nlohmann::json::array(), f = nlohmann::json::array();
  for (const SweepPoint& p : points) {
    e.push_back(p.epsilon);
    d.push_back(p.delta);
    r.push_back(number_or_null(p.r));
    l.push_back(p.lambda);
    f.push_back(p.feasible);
  }
  j["sweep"] = {{"epsilon", e}, {"delta", d}, {"r", r}, {"lambda", l}, {"feasible", f}};
  if (options.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::ostringstream out;
    out << std::setprecision(6) << std::setw(14) << "epsilon" << std::setw(14) << "delta"
        << std::setw(14) << "r" << std::setw(14) << "lambda" << "\n";
    for (const SweepPoint& p : points)
      out << std::setw(14) << p.epsilon << std::setw(14) << p.delta << std::setw(14) << p.r
          << std::setw(14) << p.lambda << "\n";
    std::cout << out.str();
  }
}

void run_inverse(const Options& options, const Problem& problem, const SimilarityInput& input) {
  const int L = problem.num_layers();
  if (options.from_layer < 1 || options.from_layer > L)
    throw Error("--from-layer is " + std::to_string(options.from_layer) + ", expected 1.." +
                std::to_string(L));
  if (input.shape == RelationShape::box)
    throw Error(problem.source_path + ": --inverse-delta is the ellipsoid's query; with [similarity] shape = \"box\" "
                "use --sweep (the box's self-pair δ over ε)");
  if (input.feedback != FeedbackMode::none)
    throw Error(problem.source_path + ": --inverse-delta is the query of u = û; with [interface] feedback use --sweep "
                "(the self-pair δ over ε through the interface, as the synthesis quantifies it)");
  const double epsilon_from = input.epsilon[static_cast<std::size_t>(options.from_layer - 1)];
  const Eigen::MatrixXd D = input.D ? *input.D : compute_weighting_matrix(input, input.epsilon.front());
  const InverseQueryResult result =
      smallest_epsilon_for_delta(input, D, epsilon_from, *options.inverse_delta);
  if (options.json) {
    nlohmann::json j;
    j["from_layer"] = options.from_layer;
    j["epsilon_from"] = epsilon_from;
    j["target_delta"] = *options.inverse_delta;
    j["epsilon_to"] = result.epsilon_to;
    j["delta"] = result.pair.delta;
    j["r"] = result.pair.r;
    j["lambda"] = result.pair.lambda;
    std::cout << j.dump(2) << "\n";
  } else {
    std::ostringstream out;
    out << std::setprecision(6) << "from layer " << options.from_layer << " (epsilon = " << epsilon_from
        << "): smallest epsilon_to with delta <= " << *options.inverse_delta << " is "
        << result.epsilon_to << " (delta = " << result.pair.delta << ", r = " << result.pair.r << ")\n";
    std::cout << out.str();
  }
}

}  // namespace

void add_quantify_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<Options>();
  auto* sub = app.add_subcommand("quantify", "Similarity quantification: D, delta, r, lambda, F per layer pair");
  sub->add_option("PROBLEM", options->problem, "problem file (TOML)")->required();
  sub->add_flag("--json", options->json, "print one JSON object on stdout");
  sub->add_flag("--sweep", options->sweep, "trade-off of a single layer: self-pair delta over a range of epsilon");
  sub->add_option("--sweep-min", options->sweep_min, "smallest epsilon of the sweep (default: half the smallest layer's)");
  sub->add_option("--sweep-max", options->sweep_max, "largest epsilon of the sweep (default: twice the largest layer's)");
  sub->add_option("--sweep-points", options->sweep_points, "number of epsilon values, evenly spaced (default 20)")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--csv", options->csv, "sweep as CSV: epsilon,delta,r,lambda");
  sub->add_option("--inverse-delta", options->inverse_delta,
                  "smallest epsilon_to whose pair from --from-layer has delta <= this target");
  sub->add_option("--from-layer", options->from_layer, "layer (1-based) of the inverse query (default 1)");
  sub->add_option("--reduction-budget", options->reduction_budget,
                  "with [reduction]: the smallest epsilon_r for this delta_r budget (instead of reduction.truncation)");
  sub->callback([options, &exit_code] {
    if (options->csv && !options->sweep) throw Error("--csv needs --sweep");
    if (options->sweep && options->inverse_delta) throw Error("--sweep and --inverse-delta exclude each other");
    if (!options->sweep && (options->sweep_min || options->sweep_max))
      throw Error("--sweep-min/--sweep-max need --sweep");
    const Problem full_problem = load_problem(options->problem);
    if (options->reduction_budget && !full_problem.reduction)
      throw Error("--reduction-budget needs a problem with a [reduction] table");
    if (options->reduction_budget && !(*options->reduction_budget > 0.0 && *options->reduction_budget < 0.5))
      throw Error("--reduction-budget must lie in (0, 0.5)");
    std::optional<ReducedSetup> reduced;
    if (full_problem.reduction) reduced = reduced_setup(full_problem);
    // The grid layers are quantified on the grid's model (M_r with a reduction).
    const Problem& problem = reduced ? reduced->grid_problem : full_problem;
    const LinearModel model = grid_linear_model(problem, reduced.has_value());
    const Grid grid = make_grid(problem, model);
    // The deviation set depends on the abstraction the synthesis would build.
    const AbstractionChoice choice = problem_abstraction_choice(problem, model, grid, problem_dfa(problem));
    const SimilarityInput input = similarity_input(problem, model, grid, choice.method);
    std::fprintf(stderr, "mlsr: abstraction %s (%s): deviation set box[-%s g, %s g]\n",
                 abstraction_method_name(choice.method), choice.reason.c_str(),
                 choice.method == AbstractionMethod::snapped ? "1" : "1/2",
                 choice.method == AbstractionMethod::snapped ? "1" : "1/2");
    if (options->sweep)
      run_sweep(*options, problem, input);
    else if (options->inverse_delta)
      run_inverse(*options, problem, input);
    else if (problem.layers_auto)
      throw Error(problem.source_path + ": the problem has [layers_auto], no layers to quantify yet; run `mlsr tune` "
                  "and quantify the file it writes, or use --sweep");
    else
      run_layers(*options, reduced ? full_problem : problem, model, input, reduced);
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
