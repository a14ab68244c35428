// mlsr.Problem, mlsr.quantify, mlsr.synthesize and mlsr.tune (docs/python.md).
// Problems are validated by the same parser as the command line (common/spec/problem.hpp);
// the synthesis is synth/pipeline/synthesis.hpp's, so its results are the CLI's bit for bit.
#include <optional>
#include <string>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "common/core/error.hpp"
#include "common/core/memory.hpp"
#include "common/spec/problem.hpp"
#include "python/bindings.hpp"
#include "python/json_to_python.hpp"
#include "synth/pipeline/dp_checkpoint_file.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/report/info_report.hpp"
#include "synth/report/quantify_report.hpp"
#include "synth/report/synth_report.hpp"
#include "synth/report/tune_report.hpp"
#include "synth/search/tuned_problem_file.hpp"
#include "synth/search/variant_search.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr::python {
namespace {

// The OpenMP threads of one call (None: 0, OpenMP's default), passed down in the options
// (common/core/thread_count.hpp): OpenMP's own count is never set, so calls from two Python
// threads with different counts (the GIL released by long_call) do not interfere.
int threads_of(std::optional<int> threads) {
  if (!threads) return 0;
  if (*threads < 1) throw Error("threads = " + std::to_string(*threads) + ": give a positive count, or None for all cores");
  return *threads;
}

// mlsr.Problem.info(): `mlsr info --json` (synth/report/info_report.hpp), in one process.
py::object problem_info(const Problem& p, std::optional<double> memory_limit_gib) {
  if (memory_limit_gib && !(*memory_limit_gib > 0))
    throw Error("memory_limit_gib = " + std::to_string(*memory_limit_gib) + ": give a positive number of GiB");
  return to_python(to_json(info_report(p, {memory_limit_gib.value_or(0.0), nullptr})));
}

// mlsr.quantify: `mlsr quantify --json` (synth/report/quantify_report.hpp).
py::object quantify_problem(const Problem& p) {
  return to_python(long_call([&] { return to_json(quantify_report(p, quantify_setup(p))); }));
}

// The Python object of a policy with its synthesis report (`mlsr synth --json`) as .report;
// output: the policy file written first, as `mlsr synth -o` does.
py::object policy_with_report(const Synthesis& s, const std::optional<std::string>& output) {
  const SharedPolicy table = long_call([&] {
    auto t = std::make_shared<PolicyTable>(make_policy_table(s));
    if (output) write_policy_file(*output, *t);
    return t;
  });
  const nlohmann::json report =
      to_json(SynthReport{&s, table.get(), output.value_or(""), {peak_resident_bytes()}, s.threads, 1});
  py::object policy = py::cast(table);
  policy.attr("report") = to_python(report);
  return policy;
}

py::object synthesize_problem(const Problem& p, std::optional<int> threads, bool progress,
                              std::optional<std::string> output, std::optional<std::string> checkpoint,
                              double checkpoint_every) {
  SynthesisOptions options;
  options.threads = threads_of(threads);
  options.progress = progress;
  if (!(checkpoint_every >= 0.0)) throw Error("checkpoint_every = " + std::to_string(checkpoint_every) + ": give seconds ≥ 0");
  options.checkpoint_dir = checkpoint.value_or("");  // docs/checkpoint.md
  options.checkpoint_every = checkpoint_every;
  py::object policy;
  if (!p.layers_auto) {
    const Synthesis s = long_call([&] { return synthesize(p, options); });
    policy = policy_with_report(s, output);
  } else {
    LayerSearchOptions so;
    so.synthesis = options;
    const LayerSearchResult r = long_call([&] { return search_layers(p, so); });
    policy = policy_with_report(r.synthesis, output);
  }
  if (checkpoint) remove_checkpoint(*checkpoint);
  return policy;
}

// The search of `mlsr tune` (shape × interface × mode × layers, synth/search/variant_search.hpp);
// returns the tuned problem (explicit layers, its .report `mlsr tune --json`), its policy and the
// winning variant's evaluations. output: the tuned problem file written, as `mlsr tune -o` does.
py::tuple tune_problem(const Problem& p, std::optional<double> budget_seconds, std::optional<int> threads,
                       bool progress, std::optional<std::string> output) {
  if (!p.layers_auto && !budget_seconds)
    throw Error(p.source_path + ": mlsr.tune on a problem without [layers_auto] needs budget_seconds (the search's "
                "wall-clock budget)");
  if (budget_seconds && !(*budget_seconds > 0))
    throw Error("budget_seconds = " + std::to_string(*budget_seconds) + ": give a positive number of seconds");
  const int count = threads_of(threads);
  const VariantSearchResult vr = long_call([&] {
    VariantSearchOptions options;
    options.budget_seconds = budget_seconds.value_or(0.0);
    options.layers.synthesis.threads = count;
    options.layers.synthesis.progress = progress;
    return search_variants(p, options);
  });
  const LayerSearchResult& r = vr.best;
  if (output) write_tuned_problem(*output, r);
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
  py::object tuned = py::cast(parse_problem(tuned_problem_text(vr.input, r), p.source_path));
  TuneReport report{&r, output.value_or(""), p.initial_state, ""};
  report.variants = &vr;
  report.layers_requested = requested_layer_count(p);
  tuned.attr("report") = to_python(to_json(report));
  return py::make_tuple(tuned, std::make_shared<PolicyTable>(make_policy_table(r.synthesis)), evaluations);
}

}  // namespace

void register_problem(py::module_& m) {
  py::class_<Problem> problem(m, "Problem", py::dynamic_attr(),
                              "A validated problem (SPEC §10): model, grid, formula and layers.");
  // A problem from mlsr.tune carries the search's report (`mlsr tune --json`); others None.
  problem.attr("report") = py::none();
  problem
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
      .def("info", &problem_info, py::arg("memory_limit_gib") = py::none(),
           "Sizes before any heavy work, as `mlsr info --json`: cells, inputs, DFA states, the abstraction method "
           "auto picks and why, the memory bounds and the DP's memory (memory_limit_gib None: 80 % of RAM).")
      .def("__repr__", [](const Problem& p) { return "<mlsr.Problem '" + p.name + "' from " + p.source_path + ">"; });

  m.def("quantify", &quantify_problem, py::arg("problem"),
        "Similarity quantification (SPEC §5): the relation (D or a box's w) and, per pair of layers, δ, r, λ, F "
        "(and K with an interface; R_r with a [reduction]), the dict of `mlsr quantify --json`.");
  m.def("synthesize", &synthesize_problem, py::arg("problem"), py::arg("threads") = py::none(),
        py::arg("progress") = false, py::arg("output") = py::none(), py::arg("checkpoint") = py::none(),
        py::arg("checkpoint_every") = 300.0,
        "The whole synthesis (as `mlsr synth`; [layers_auto] runs the layer search first). Returns a Policy whose "
        ".report is the dict of `mlsr synth --json`; output: write the policy file there too. "
        "Releases the GIL; Ctrl-C stops it between sweeps (KeyboardInterrupt). checkpoint: a folder for the DP's "
        "checkpoints (as `mlsr synth --checkpoint`, docs/checkpoint.md): written every checkpoint_every seconds, "
        "at the end of value iteration and on Ctrl-C; the same call resumes from it; removed on success.");
  m.def("tune", &tune_problem, py::arg("problem"), py::arg("budget_seconds") = py::none(),
        py::arg("threads") = py::none(), py::arg("progress") = false, py::arg("output") = py::none(),
        "The search of `mlsr tune` (shape × interface × mode × the layer search of SPEC §13): returns (tuned Problem with explicit "
        "layers and .report the dict of `mlsr tune --json`, its Policy, the list of evaluated configurations); "
        "output: write the tuned problem file there too.");
}

}  // namespace mlsr::python
