// How the library's errors and Ctrl-C reach Python: mlsr::Error of kind bad_input is
// mlsr.InputError (a ValueError: the CLI's message, naming the key, the value and what is
// accepted), internal is mlsr.InternalError, and an interrupted long call is KeyboardInterrupt.
#include <chrono>
#include <string>

#include "common/core/error.hpp"
#include "python/bindings.hpp"

namespace mlsr::python {

bool python_interrupted() {
  using Clock = std::chrono::steady_clock;
  static thread_local Clock::time_point last{};  // per calling thread (two Python threads at once)
  const Clock::time_point now = Clock::now();
  if (now - last < std::chrono::milliseconds(50)) return false;
  last = now;
  py::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() == 0) return false;
  PyErr_Clear();  // the call ends with KeyboardInterrupt from the error translator instead
  return true;
}


void register_errors(py::module_& m) {
  static py::exception<Error> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<Error> internal_error(m, "InternalError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      if (std::string(e.what()) == interrupted_message) {
        PyErr_SetNone(PyExc_KeyboardInterrupt);
      } else if (e.kind() == ErrorKind::bad_input) {
        input_error(e.what());
      } else {
        internal_error(e.what());
      }
    }
  });
}

}  // namespace mlsr::python
