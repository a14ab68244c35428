// mlsr.Policy (a policy table, SPEC §7), mlsr.load_policy and mlsr.verify (SPEC §8).
// The arrays are numpy views of the table's own storage (no copies, read-only); each view
// keeps its policy alive.
#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "python/bindings.hpp"
#include "python/json_to_python.hpp"
#include "synth/report/query_report.hpp"
#include "verify/verifier.hpp"
#include "verify/verify_report.hpp"

namespace mlsr::python {
namespace {

// A read-only numpy view of `data` with `shape` (C order), owned by `owner`.
template <typename T>
py::array view(const T* data, std::vector<py::ssize_t> shape, const py::object& owner) {
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t stride = sizeof(T);
  for (size_t k = shape.size(); k-- > 0;) {
    strides[k] = stride;
    stride *= shape[k];
  }
  py::array a(py::dtype::of<T>(), shape, strides, data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// An Eigen matrix (column-major) as a read-only numpy view.
py::array matrix_view(const Eigen::MatrixXd& M, const py::object& owner) {
  py::array a(py::dtype::of<double>(), {M.rows(), M.cols()},
              {static_cast<py::ssize_t>(sizeof(double)), static_cast<py::ssize_t>(sizeof(double) * M.rows())}, M.data(),
              owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

Eigen::VectorXd point(const PolicyTable& t, const std::vector<double>& x0, const char* what) {
  if (static_cast<int>(x0.size()) != t.user_state_dim()) {
    std::ostringstream m;
    m << what << " has " << x0.size() << " entries; expected " << t.user_state_dim() << " (the state dimension)";
    throw Error(m.str());
  }
  return Eigen::Map<const Eigen::VectorXd>(x0.data(), static_cast<Eigen::Index>(x0.size()));
}

// Policy.query: `mlsr query --json` (synth/report/query_report.hpp).
py::object query(const PolicyTable& t, const std::vector<double>& x0) {
  return to_python(to_json(query_report(t, point(t, x0, "x0"))));
}

// The model in the user's state frame, w ~ N(0, I): x⁺ = A x + B u + offset + Bw w.
py::dict model(const PolicyTable& t) {
  py::dict d;
  const Eigen::MatrixXd& R = t.frame;
  if (t.reduction) {
    const ReducedModel& m = t.reduction->model;
    d["A"] = m.A;
    d["B"] = m.B;
    d["C"] = m.C;
    d["Bw"] = m.Bw;
    d["offset"] = m.a;
  } else {
    d["A"] = Eigen::MatrixXd(R * t.A * R.transpose());
    d["B"] = Eigen::MatrixXd(R * t.B);
    d["C"] = Eigen::MatrixXd(t.C * R.transpose());
    d["Bw"] = Eigen::MatrixXd(R * t.Bw);
    d["offset"] = Eigen::VectorXd(R * t.offset);
  }
  return d;
}

py::dict verify(const PolicyTable& t, std::optional<std::int64_t> samples, std::optional<std::uint64_t> seed,
                std::optional<std::int64_t> horizon, std::optional<int> threads, int every,
                std::optional<std::vector<std::vector<double>>> initial_states) {
  VerifyOptions o = default_verify_options(t);
  if (samples) o.samples = *samples;
  if (seed) o.seed = *seed;
  if (horizon) o.horizon = *horizon;
  if (threads) o.threads = *threads;
  o.every = every;
  PolicyTable with_states;
  const PolicyTable* table = &t;
  if (initial_states) {  // the verifier reads its explicit states from the table's settings
    with_states = t;
    with_states.verify.initial_states.clear();
    for (const auto& x : *initial_states) with_states.verify.initial_states.push_back(point(t, x, "an initial state"));
    table = &with_states;
  }
  const VerifyResult r = long_call([&] { return verify_policy(*table, o); });
  // `mlsr verify --json` (verify/verify_report.hpp), and the recorded trajectories, which the
  // command line writes to its -o file only.
  py::dict d = to_python(to_json(VerifyReport{table, &o, &r, ""})).cast<py::dict>();
  py::list trajectories;
  for (size_t k = 0; k < r.trajectories.size(); ++k) {
    const TrajectoryRecord& rec = r.trajectories[k];
    py::dict e;
    e["initial_state"] = r.trajectory_state[k];
    const Eigen::Index len = static_cast<Eigen::Index>(rec.length());
    e["x"] = Eigen::MatrixXd(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        rec.x.data(), len, rec.dim));
    e["x_hat"] = Eigen::MatrixXd(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        rec.x_hat.data(), len, rec.dim));
    e["layer"] = rec.layer;
    e["dfa_state"] = rec.dfa_state;
    e["outcome"] = trajectory_outcome_name(rec.outcome);
    trajectories.append(e);
  }
  d["trajectories"] = trajectories;
  return d;
}

}  // namespace

void register_policy(py::module_& m) {
  py::class_<PolicyTable, SharedPolicy> c(m, "Policy", py::dynamic_attr(),
      "A synthesised controller and its guarantee (the contents of a policy file, SPEC §7). Arrays are "
      "read-only numpy views without copies; layers and DFA states are 0-based, as in the file.");
  // A policy from mlsr.synthesize carries its synthesis report (`mlsr synth --json`); a loaded one None.
  c.attr("report") = py::none();
  const auto L = [](const PolicyTable& t) { return static_cast<py::ssize_t>(t.num_layers()); };
  const auto Q = [](const PolicyTable& t) { return static_cast<py::ssize_t>(t.num_states()); };
  const auto N = [](const PolicyTable& t) { return static_cast<py::ssize_t>(t.num_cells()); };
  c.def_property_readonly("value", [=](py::object self) {
     const auto& t = self.cast<const PolicyTable&>();
     return view(t.value.data(), {L(t), Q(t), N(t)}, self);
   }, "V(x̂, q, i) as (layers, DFA states, cells).")
      .def_property_readonly("input", [=](py::object self) {
        const auto& t = self.cast<const PolicyTable&>();
        return view(t.input.data(), {L(t), Q(t), N(t)}, self);
      }, "The index into `inputs` of the action per (layer, DFA state, cell); -1 where none.")
      .def_property_readonly("next_layer", [=](py::object self) {
        const auto& t = self.cast<const PolicyTable&>();
        return view(t.next_layer.data(), {L(t), Q(t), N(t)}, self);
      }, "The layer j switched to per (layer, DFA state, cell), 0-based.")
      .def_property_readonly("initial_lower_bound", [=](py::object self) {
        const auto& t = self.cast<const PolicyTable&>();
        return view(t.initial_lower_bound.data(), {N(t)}, self);
      }, "The guaranteed lower bound from each cell centre x0 = x̂ (SPEC §6).")
      .def_property_readonly("initial_horizon_bound", [=](py::object self) -> py::object {
        const auto& t = self.cast<const PolicyTable&>();
        if (t.horizon == 0) return py::none();
        return view(t.initial_horizon_bound.data(), {N(t)}, self);
      }, "The stored policy's bound within `horizon` steps from each cell centre (None in files without it).")
      .def_property_readonly("horizon", [](const PolicyTable& t) {
        return t.horizon > 0 ? py::object(py::int_(t.horizon)) : py::object(py::none());
      }, "The horizon (steps) of initial_horizon_bound: the problem's verify.horizon; None in files without it.")
      .def_property_readonly("centers", [](py::object self) {
        return matrix_view(self.cast<const PolicyTable&>().centers, self);
      }, "Cell centres (cells × n), grid frame.")
      .def_property_readonly("inputs", [](py::object self) {
        return matrix_view(self.cast<const PolicyTable&>().inputs, self);
      }, "The abstract inputs Û (inputs × m).")
      .def_property_readonly("epsilon", [](const PolicyTable& t) { return Eigen::VectorXd(t.epsilon); })
      .def_property_readonly("delta", [](const PolicyTable& t) { return Eigen::MatrixXd(t.delta); },
                             "δ_ij used by the DP (row = from-layer).")
      .def_property_readonly("D", [](const PolicyTable& t) { return Eigen::MatrixXd(t.set.D); })
      .def_property_readonly("num_layers", &PolicyTable::num_layers)
      .def_property_readonly("num_dfa_states", &PolicyTable::num_states)
      .def_property_readonly("num_cells", &PolicyTable::num_cells)
      .def_property_readonly("converged", [](const PolicyTable& t) { return t.converged; })
      .def_property_readonly("iterations", [](const PolicyTable& t) { return t.iterations; })
      .def_property_readonly("residual", [](const PolicyTable& t) { return t.residual; })
      .def_property_readonly("certified", [](const PolicyTable& t) { return t.certified; })
      .def_property_readonly("gap", [](const PolicyTable& t) {
        return t.gap >= 0 ? py::object(py::float_(t.gap)) : py::object(py::none());
      }, "The certified gap (upper − lower value, max over states), or None when no upper bound was certified.")
      .def_property_readonly("abstraction_method", [](const PolicyTable& t) { return t.abstraction_method; })
      .def_property_readonly("problem_text", [](const PolicyTable& t) { return t.problem_text; })
      .def_property_readonly("initial_state", [](const PolicyTable& t) { return t.initial_state; })
      .def_property_readonly("bound_at_initial_state", [](const PolicyTable& t) {
        const PolicySummary s = summarize_policy(t);
        return s.at_initial_state ? py::object(py::float_(s.at_initial_state->lower_bound)) : py::object(py::none());
      }, "The guaranteed bound at the problem's [synthesis] initial_state (None when the problem names none).")
      .def_property_readonly("horizon_bound_at_initial_state", [](const PolicyTable& t) {
        const PolicySummary s = summarize_policy(t);
        return s.at_initial_state && t.horizon > 0 ? py::object(py::float_(s.at_initial_state->horizon_bound))
                                                   : py::object(py::none());
      }, "The stored policy's bound within `horizon` steps at the initial_state (None without either).")
      .def_property_readonly("model", &model,
                             "The normalised model in the state frame (w ~ N(0, I)): dict of A, B, C, Bw, offset.")
      .def("query", &query, py::arg("x0"),
           "Bound, layer (1-based), DFA state, first input and expected steps from x0: the dict of `mlsr query --json`.")
      .def("save", [](const PolicyTable& t, const std::string& path) { write_policy_file(path, t); }, py::arg("path"),
           "Writes the policy file (HDF5, atomically: a temporary file renamed).")
      .def("__repr__", [](const PolicyTable& t) {
        std::ostringstream s;
        s << "<mlsr.Policy '" << t.problem_name << "': " << t.num_cells() << " cells, " << t.num_layers() << " layer(s), "
          << t.num_states() << " DFA states>";
        return s.str();
      });

  m.def("load_policy", [](const std::string& path) { return std::make_shared<PolicyTable>(read_policy_file(path)); },
        py::arg("path"), "Reads a policy file as untrusted input (InputError for a damaged or foreign file).");
  m.def("verify", &verify, py::arg("policy"), py::arg("samples") = py::none(), py::arg("seed") = py::none(),
        py::arg("horizon") = py::none(), py::arg("threads") = py::none(), py::arg("every") = 1,
        py::arg("initial_states") = py::none(),
        "Monte-Carlo verification of the coupled M̂‖M (SPEC §8): the dict of `mlsr verify --json` (per initial state "
        "the bound, the measured frequency and its Clopper–Pearson interval; exit rates against δ) and the recorded "
        "trajectories. Releases the GIL.");
}

}  // namespace mlsr::python
