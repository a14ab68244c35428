// mlsr.Controller: the refined controller of SPEC §8 (and §12 for reduced policies) for a
// control loop the user writes: input() gives u for the current state, observe(x⁺)
// advances the abstract state, the DFA state and the layer from the measured state (the
// coupling uses the realised noise, recovered as Bw⁺(x⁺ − A x − B u − a), or given).
// Its random engine is the verifier's stream (seed, initial state, trajectory), so a loop
// that draws its noise with sample_noise() runs the trajectory `mlsr verify` runs.
#include <cstdint>
#include <memory>
#include <optional>
#include <utility>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "common/core/error.hpp"
#include "python/bindings.hpp"
#include "verify/maximal_coupling.hpp"
#include "verify/random_stream.hpp"
#include "verify/reduced_controller.hpp"
#include "verify/refined_controller.hpp"

namespace mlsr::python {
namespace {

class Controller {
 public:
  Controller(SharedPolicy policy, const Eigen::VectorXd& x0, std::uint64_t seed, std::pair<std::uint64_t, std::uint64_t> stream)
      : policy_(std::move(policy)), rng_(stream_engine(seed, stream.first, stream.second)) {
    if (policy_->reduction) reduced_.emplace(*policy_);
    else refined_.emplace(*policy_);
    w_.resize(policy_->reduction ? policy_->reduction->model.Bw.cols() : policy_->Bw.cols());
    reset(x0);
  }

  std::string reset(const Eigen::VectorXd& x0) {
    if (x0.size() != policy_->user_state_dim())
      throw Error("x0 has " + std::to_string(x0.size()) + " entries; expected " +
                  std::to_string(policy_->user_state_dim()) + " (the state dimension)");
    const RunStart start = make_run_start(*policy_, x0);
    if (reduced_) reduced_->reset(start);
    else refined_->reset(start);
    return status();
  }

  std::string status() const { return run_status_name(grid().status()); }

  Eigen::VectorXd input() const {
    require_running("input");
    return reduced_ ? reduced_->applied_input() : refined_->input();
  }

  // w ~ N(0, I_p) from the controller's stream, as the verifier draws it before a step.
  Eigen::VectorXd sample_noise() {
    draw_standard_normal({w_.data(), static_cast<size_t>(w_.size())}, rng_);
    return w_;
  }

  std::string observe(const Eigen::VectorXd& x_next, const std::optional<Eigen::VectorXd>& w) {
    require_running("observe");
    if (x_next.size() != policy_->user_state_dim())
      throw Error("x_next has " + std::to_string(x_next.size()) + " entries; expected " +
                  std::to_string(policy_->user_state_dim()) + " (the state dimension)");
    if (w && w->size() != w_.size())
      throw Error("w has " + std::to_string(w->size()) + " entries; expected " + std::to_string(w_.size()) +
                  " (the noise dimension)");
    if (reduced_) {
      if (w) reduced_->advance(x_next, policy_->reduction->model.Bw * *w, rng_);
      else reduced_->update(x_next, rng_);
    } else if (w) {
      const Eigen::VectorXd z = policy_->frame.transpose() * x_next;  // grid frame
      refined_->advance(z.data(), w->data(), rng_);
    } else {
      refined_->update(x_next, rng_);
    }
    return status();
  }

  int layer() const { return grid().layer(); }
  int dfa_state() const { return grid().dfa_state(); }
  std::int64_t cell() const { return grid().cell(); }
  Eigen::VectorXd state() const { return reduced_ ? reduced_->state() : refined_->state(); }
  Eigen::VectorXd abstract_state() const { return grid().abstract_state(); }
  const SharedPolicy& policy() const { return policy_; }

 private:
  const RefinedController& grid() const { return reduced_ ? reduced_->grid_controller() : *refined_; }
  void require_running(const char* what) const {
    if (grid().status() != RunStatus::running)
      throw Error(std::string("Controller.") + what + ": the run has ended (" + status() + "); reset(x0) starts another");
  }

  SharedPolicy policy_;  // the controllers below refer to it
  RandomEngine rng_;
  std::optional<RefinedController> refined_;
  std::optional<ReducedController> reduced_;
  Eigen::VectorXd w_;
};

}  // namespace

void register_controller(py::module_& m) {
  py::class_<Controller>(m, "Controller",
      "The refined controller of a policy for your own control loop (SPEC §8): input() is u for the current "
      "state; observe(x_next) advances it from the measured next state. status is 'running' until the "
      "specification is satisfied ('accepted') or the run ends ('sink', 'left_state_space', 'no_layer').")
      .def(py::init<SharedPolicy, const Eigen::VectorXd&, std::uint64_t, std::pair<std::uint64_t, std::uint64_t>>(),
           py::arg("policy"), py::arg("x0"), py::arg("seed") = 1,
           py::arg("stream") = std::pair<std::uint64_t, std::uint64_t>{0, 0},
           "Starts a run from x0 (state frame). seed and stream = (initial state index, trajectory index) choose "
           "the random stream of the coupling, the verifier's for the same numbers.")
      .def("reset", &Controller::reset, py::arg("x0"), "Starts a new run from x0 (the stream continues).")
      .def("input", &Controller::input, "The input u to apply now (raises when the run has ended).")
      .def("observe", &Controller::observe, py::arg("x_next"), py::arg("w") = py::none(),
           "Advances from the measured next state; w (the normalised noise of the step) when known, e.g. in "
           "simulation. Returns the status.")
      .def("sample_noise", &Controller::sample_noise,
           "Draws w ~ N(0, I) from the controller's stream, as the verifier does before each step.")
      .def_property_readonly("status", &Controller::status)
      .def_property_readonly("layer", &Controller::layer, "The current layer, 0-based (-1 when none).")
      .def_property_readonly("dfa_state", &Controller::dfa_state)
      .def_property_readonly("cell", &Controller::cell)
      .def_property_readonly("state", &Controller::state, "x (the full state for a reduced policy).")
      .def_property_readonly("abstract_state", &Controller::abstract_state, "x̂, the abstract state (a cell centre).")
      .def_property_readonly("policy", &Controller::policy);
}

}  // namespace mlsr::python
