// Shared pieces of the Python module `mlsr._core` (docs/python.md): how a long C++ call
// runs (without the GIL, stoppable by Ctrl-C) and the per-concern registration functions.
#pragma once

#include <memory>

#include <pybind11/pybind11.h>

#include "common/core/interruption.hpp"
#include "common/files/policy_table.hpp"

namespace mlsr::python {

namespace py = pybind11;

// True when Python has a pending signal (Ctrl-C): asks the interpreter at most every 50 ms,
// with the GIL taken for that moment only. Installed by LongCall.
bool python_interrupted();

// A long call: the GIL is released for its duration and Ctrl-C stops it at the library's
// next check_interruption() (between sweeps or trajectories), as an mlsr::Error
// ("interrupted") that the module turns into KeyboardInterrupt.
template <typename Work>
auto long_call(Work&& work) {
  struct Uninstall {
    ~Uninstall() { set_interruption_check(nullptr); }
  } uninstall;
  set_interruption_check(&python_interrupted);
  py::gil_scoped_release release;
  return work();
}

// A policy shared by the Python objects that view it (numpy arrays, controllers).
using SharedPolicy = std::shared_ptr<PolicyTable>;  // never mutated after construction

void register_errors(py::module_& m);
void register_problem(py::module_& m);
void register_policy(py::module_& m);
void register_controller(py::module_& m);

}  // namespace mlsr::python
