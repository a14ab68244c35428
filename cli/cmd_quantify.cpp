// `mlsr quantify PROBLEM [--json]`: D, δ_ij, r_ij, λ_ij, F_ij for the problem's
// layers (SPEC §5, §11). With --sweep: the single-layer trade-off δ(ε) over a
// range of ε (JSON or CSV with columns epsilon, delta, r, lambda). With
// --inverse-delta: the smallest ε_j reaching a target δ from layer --from-layer.
// D and F are reported in the problem's state frame (D_x = R D_z Rᵀ,
// F_x = F_z Rᵀ with R the grid frame), so D can be pasted into the problem file.
// With --json the only thing on stdout is one JSON object; warnings go to stderr.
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
#include "common/spec/problem.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/report/quantify_report.hpp"

namespace mlsr::cli {

namespace {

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

void print_reduction(std::ostringstream& out, const ReductionReport& r) {
  const ReducedRelation& rel = r.q.relation;
  const Eigen::Index L = r.q.composed_delta.rows();
  out << "reduction (" << r.model.method << ", r = " << r.model.reduced_dim() << " of n = " << r.model.full_dim()
      << ", " << relation_shape_name(rel.set.shape) << "): epsilon_r = " << rel.epsilon << ", delta_r = " << rel.delta
      << " (truncation radius " << rel.truncation_radius << " on " << rel.truncation_basis.cols()
      << " Gaussian directions, ";
  if (rel.set.shape == RelationShape::box) out << rel.generators.cols() << " generators";
  else out << (1L << rel.generators.cols()) << " vertices";
  out << ", " << rel.sdp_solves << " SDPs, " << r.q.seconds << " s)\nP =\n" << r.model.P << "\nc = "
      << r.model.c.transpose() << "\nQ = " << r.model.Q << "\nK_r = " << rel.K;
  if (rel.set.shape == RelationShape::box) out << "\nw_r (|e_k| <= epsilon_r w_k) = " << rel.set.box.transpose();
  else out << "\nD_r =\n" << rel.set.D;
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

void run_layers(const Options& options, const Problem& full_problem, const QuantifySetup& setup) {
  const QuantifyReport report = quantify_report(full_problem, setup, options.reduction_budget);
  const LayerSimilarity& result = report.layers;
  for (const std::string& warning : result.warnings) std::cerr << "mlsr: warning: " << warning << "\n";
  if (options.json) {
    std::cout << to_json(report).dump(2) << "\n";
    return;
  }
  const Eigen::MatrixXd& R = report.frame;
  const int L = static_cast<int>(report.epsilon.size());
  std::ostringstream out;
  out << std::setprecision(6);
  out << report.name << ": " << L << " layer(s), epsilon =";
  for (double e : report.epsilon) out << " " << e;
  if (result.set.shape == RelationShape::box)
    out << "\nrelation: box |x - x^|_k <= epsilon w_k, w (" << (report.box_given ? "given" : "computed, docs/similarity.md")
        << ", " << (R.isIdentity(0.0) ? "state" : "grid") << " frame) = " << result.set.box.transpose() << "\n";
  else
    out << "\nrelation: ellipsoid\nD (" << (report.D_given ? "given" : "computed from layer 1") << ", state frame) =\n"
        << report.state_frame_D() << "\n";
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
  out << "(" << report.seconds << " s)\n";
  if (report.reduction) print_reduction(out, *report.reduction);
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
    const QuantifySetup setup = quantify_setup(full_problem);
    const Problem& problem = setup.grid_problem;
    const SimilarityInput& input = setup.input;
    const AbstractionChoice& choice = setup.choice;
    std::fprintf(stderr, "mlsr: abstraction %s (%s): deviation set box[-%s g, %s g]\n",
                 abstraction_method_name(choice.method), choice.reason.c_str(),
                 choice.method == AbstractionMethod::snapped ? "1" : "1/2",
                 choice.method == AbstractionMethod::snapped ? "1" : "1/2");
    if (options->sweep)
      run_sweep(*options, problem, input);
    else if (options->inverse_delta)
      run_inverse(*options, problem, input);
    else
      run_layers(*options, full_problem, setup);
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
