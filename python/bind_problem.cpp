// mlsr.Problem, mlsr.quantify, mlsr.synthesize and mlsr.tune (docs/python.md).
// Problems are validated by the same parser as the command line (common/spec/problem.hpp);
// the synthesis is synth/pipeline/synthesis.hpp's, so its results are the CLI's bit for bit.
#include <omp.h>

#include <optional>
#include <string>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/abstraction_choice.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "python/bindings.hpp"
#include "synth/search/layer_search.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/pipeline/reduction_composition.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr::python {
namespace {

// OpenMP threads for one call (None: as configured), restored afterwards.
struct ThreadsFor {
  int previous = omp_get_max_threads();
  explicit ThreadsFor(std::optional<int> threads) {
    if (!threads) return;
    if (*threads < 1) throw Error("threads = " + std::to_string(*threads) + ": give a positive count, or None for all cores");
    omp_set_num_threads(*threads);
  }
  ~ThreadsFor() { omp_set_num_threads(previous); }
};

// The grid of a problem (reduced when it has a [reduction]), errors naming the file: the
// library's grid_setup (synth/pipeline/synthesis.hpp), as `mlsr info` and the synthesis use it.

py::dict problem_info(const Problem& p) {
  const GridSetup g = grid_setup(p);
  const Eigen::MatrixXd inputs = make_input_points(g.grid_problem.input_space, g.grid_problem.input_points);
  const Dfa dfa = problem_dfa(p);
  const AbstractionSize size = estimate_abstraction_size(g.grid, g.model, inputs.rows(), g.grid_problem.truncation_tolerance);
  const AbstractionChoice choice = problem_abstraction_choice(g.grid_problem, g.model, g.grid, dfa);
  py::dict d;
  d["name"] = p.name;
  d["state_dimension"] = p.state_dim();
  d["grid_dimension"] = p.grid_dim();
  d["input_dimension"] = p.input_dim();
  d["cells"] = g.grid_problem.cells;
  d["num_cells"] = g.grid.num_cells;
  d["inside_cells"] = size.inside_cells;
  d["num_inputs"] = inputs.rows();
  d["num_dfa_states"] = dfa.num_states;
  d["num_layers"] = p.layers_auto ? p.layers_auto->most_layers() : p.num_layers();
  d["layers_auto"] = p.layers_auto.has_value();
  d["abstraction_method"] = abstraction_method_name(choice.method);
  d["abstraction_choice"] = choice.reason;
  d["exact_nonzeros_bound"] = size.nonzeros_bound;
  d["exact_bytes_bound"] = size.bytes_bound;
  return d;
}

// R_r and the composed numbers (synth/pipeline/reduction_composition.hpp), as `mlsr quantify --json`'s "reduction".
py::dict reduction_dict(const Problem& p, const GridSetup& g, const LayerSimilarity& s, const std::vector<double>& eps) {
  const ReducedSetup reduced = reduced_setup(p);
  const ReductionQuantification q = long_call([&] { return quantify_and_compose(p, reduced, g.model, s, eps); });
  py::dict d;
  d["method"] = reduced.model.method;
  d["shape"] = relation_shape_name(q.relation.shape);
  d["epsilon"] = q.relation.epsilon;
  d["delta"] = q.relation.delta;
  if (q.relation.shape == RelationShape::box) d["box"] = q.relation.box;
  else d["D"] = q.relation.D;
  d["K"] = q.relation.K;
  d["P"] = reduced.model.P;
  d["c"] = reduced.model.c;
  d["interface_input_lower"] = q.interface_inputs.lower;
  d["interface_input_upper"] = q.interface_inputs.upper;
  if (p.interface.feedback != FeedbackMode::none) {  // Û: U_r less the grid interface's margin
    d["grid_input_lower"] = q.grid_inputs.lower;
    d["grid_input_upper"] = q.grid_inputs.upper;
  }
  d["composed_delta"] = q.composed_delta;
  py::list outputs;
  for (const OutputSet& o : q.composed_outputs) {
    if (o.is_box) outputs.append(o.radii);
    else outputs.append(o.radius);
  }
  d["composed_output"] = outputs;
  return d;
}

py::dict quantify_problem(const Problem& p) {
  if (p.layers_auto)
    throw Error(p.source_path + ": [layers_auto] has no layers to quantify; run mlsr.tune first");
  const GridSetup g = grid_setup(p);
  const Dfa dfa = problem_dfa(p);
  const AbstractionChoice choice = problem_abstraction_choice(g.grid_problem, g.model, g.grid, dfa);
  const SimilarityInput input = similarity_input(g.grid_problem, g.model, g.grid, choice.method);
  const LayerSimilarity s = long_call([&] { return quantify_layers(input); });
  py::dict d;
  std::vector<double> eps;
  for (const auto& l : p.layers) eps.push_back(l.epsilon);
  d["epsilon"] = eps;
  d["D"] = s.D;
  d["delta"] = s.delta;
  d["r"] = s.r;
  d["lambda"] = s.lambda;
  py::list F;
  for (const auto& row : s.F) {
    py::list r;
    for (const auto& f : row) r.append(f);
    F.append(r);
  }
  d["F"] = F;
  d["abstraction_method"] = abstraction_method_name(choice.method);
  d["warnings"] = s.warnings;
  if (p.reduction) d["reduction"] = reduction_dict(p, g, s, eps);  // the grid layers' own δ above, composed here
  return d;
}

SharedPolicy synthesize_problem(const Problem& p, std::optional<int> threads, bool progress) {
  ThreadsFor scope(threads);
  return long_call([&] {
    SynthesisOptions options;
    options.progress = progress;
    if (!p.layers_auto) return std::make_shared<PolicyTable>(make_policy_table(synthesize(p, options)));
    LayerSearchOptions so;
    so.synthesis = options;
    const LayerSearchResult r = search_layers(p, so);
    return std::make_shared<PolicyTable>(make_policy_table(r.synthesis));
  });
}

// The layer search; returns the tuned problem (explicit layers) and the evaluations.
py::tuple tune_problem(const Problem& p, std::optional<double> budget_seconds, std::optional<int> threads,
                       bool progress) {
  if (!p.layers_auto) throw Error(p.source_path + ": mlsr.tune needs a problem with [layers_auto]");
  Problem q = p;
  if (budget_seconds) {
    if (!(*budget_seconds > 0))
      throw Error("budget_seconds = " + std::to_string(*budget_seconds) + ": give a positive number of seconds");
    q.layers_auto->budget_seconds = *budget_seconds;
  }
  ThreadsFor scope(threads);
  LayerSearchResult r = long_call([&] {
    LayerSearchOptions so;
    so.synthesis.progress = progress;
    return search_layers(q, so);
  });
  py::list evaluations;
  for (const auto& c : r.configurations) {
    py::dict e;
    e["stage"] = c.stage;
    e["epsilon"] = c.epsilon;
    e["delta"] = c.delta;
    e["evaluated"] = c.evaluated;
    e["objective"] = c.objective;
    e["bound_at_initial_state"] = c.bound_at_initial_state;
    e["mean_bound"] = c.mean_bound;
    e["seconds"] = c.seconds;
    e["failure"] = c.failure;
    evaluations.append(e);
  }
  Problem tuned = parse_problem(tuned_problem_text(q, r), p.source_path);
  return py::make_tuple(tuned, std::make_shared<PolicyTable>(make_policy_table(r.synthesis)), evaluations);
}

}  // namespace

void register_problem(py::module_& m) {
  py::class_<Problem>(m, "Problem", "A validated problem (SPEC §10): model, grid, formula and layers.")
      .def_static("from_file", &load_problem, py::arg("path"),
                  "Reads and validates a problem file (TOML); raises InputError naming the key, value and what is accepted.")
      .def_static("from_toml", &parse_problem, py::arg("text"), py::arg("source") = "<string>",
                  "Parses and validates a problem from TOML text; `source` names it in error messages.")
      .def_property_readonly("name", [](const Problem& p) { return p.name; })
      .def_property_readonly("source_text", [](const Problem& p) { return p.source_text; }, "The TOML text as given.")
      .def_property_readonly("formula", [](const Problem& p) { return p.formula; })
      .def_property_readonly("state_dimension", &Problem::state_dim)
      .def_property_readonly("input_dimension", &Problem::input_dim)
      .def_property_readonly("num_layers", &Problem::num_layers, "Explicit layers (0 with [layers_auto]).")
      .def_property_readonly("epsilon", [](const Problem& p) {
        std::vector<double> e;
        for (const auto& l : p.layers) e.push_back(l.epsilon);
        return e;
      })
      .def_property_readonly("initial_state", [](const Problem& p) { return p.initial_state; })
      .def("info", &problem_info,
           "Sizes before any heavy work: cells, inputs, DFA states, the abstraction method auto picks and why.")
      .def("__repr__", [](const Problem& p) { return "<mlsr.Problem '" + p.name + "' from " + p.source_path + ">"; });

  m.def("quantify", &quantify_problem, py::arg("problem"),
        "Similarity quantification (SPEC §5): D and, per pair of layers, δ, r, λ and F, as `mlsr quantify --json`.");
  m.def("synthesize", &synthesize_problem, py::arg("problem"), py::arg("threads") = py::none(),
        py::arg("progress") = false,
        "The whole synthesis (as `mlsr synth`; [layers_auto] runs the layer search first). Returns a Policy. "
        "Releases the GIL; Ctrl-C stops it between sweeps (KeyboardInterrupt).");
  m.def("tune", &tune_problem, py::arg("problem"), py::arg("budget_seconds") = py::none(),
        py::arg("threads") = py::none(), py::arg("progress") = false,
        "The layer search of [layers_auto] (SPEC §13, as `mlsr tune`): returns (tuned Problem with explicit "
        "layers, its Policy, the list of evaluated configurations).");
}

}  // namespace mlsr::python
