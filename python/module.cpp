// The compiled part of the Python package `mlsr` (python/mlsr/__init__.py re-exports it).
#include <pybind11/pybind11.h>

#include "mlsr/version.hpp"
#include "python/bindings.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "mlsr: provably correct control of linear stochastic systems (compiled core; use `import mlsr`)";
  m.attr("__version__") = mlsr::version_string;
  mlsr::python::register_errors(m);
  mlsr::python::register_problem(m);
  mlsr::python::register_policy(m);
  mlsr::python::register_controller(m);
}
