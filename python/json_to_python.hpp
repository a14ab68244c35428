// The one conversion of a command's report (synth/report/, verify/verify_report.hpp) to Python:
// nlohmann::json → dict / list / str / int / float / bool / None, so that a result's dict is the
// command line's `--json` object by construction. A non-finite number becomes None, as the JSON
// text writes it (null).
#pragma once

#include <nlohmann/json.hpp>
#include <pybind11/pybind11.h>

namespace mlsr::python {

pybind11::object to_python(const nlohmann::json& value);

}  // namespace mlsr::python
