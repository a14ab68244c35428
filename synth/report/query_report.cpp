#include "synth/report/query_report.hpp"

#include <cmath>
#include <sstream>

#include "common/core/error.hpp"
#include "common/files/json_values.hpp"

namespace mlsr {

QueryReport query_report(const PolicyTable& t, const Eigen::VectorXd& x0) {
  if (x0.size() != t.user_state_dim()) {
    std::ostringstream m;
    m << "--x0 has " << x0.size() << " entries; expected " << t.user_state_dim() << " (state dimension)";
    throw Error(m.str());
  }
  QueryReport r;
  r.x0 = x0;
  r.decision = initial_decision(t, x0);
  const InitialDecision& d = r.decision;
  r.horizon = t.horizon;
  if (d.input >= 0) r.input = Eigen::VectorXd(t.inputs.row(d.input).transpose());
  if (d.cell >= 0) r.cell_center = Eigen::VectorXd(t.frame * t.centers.row(d.cell).transpose());
  if (d.dfa_state >= 0) {
    r.accepting = t.dfa.accepting[static_cast<size_t>(d.dfa_state)];
    r.sink = t.dfa.sink[static_cast<size_t>(d.dfa_state)];
  }
  r.steps_text = "not recorded (progress_slack = 0 or not applied, or an older or distributed synthesis)";
  if (!t.expected_steps.empty() && d.cell >= 0 && d.dfa_state >= 0) {
    if (r.accepting) {
      r.expected_steps = 0.0;
      r.steps_text = "0 (accepting)";
    } else if (d.layer >= 0) {
      const double steps = t.expected_steps[static_cast<size_t>(t.index(d.layer, d.dfa_state, d.cell))];
      if (std::isfinite(steps)) r.expected_steps = steps;
      r.steps_text = std::isfinite(steps) ? std::to_string(steps) : "unbounded (the policy may never decide from here)";
    } else {
      r.steps_text = "none (no layer applies)";
    }
  }
  r.progress_slack = t.progress_slack;
  return r;
}

nlohmann::json to_json(const QueryReport& r) {
  const InitialDecision& d = r.decision;
  nlohmann::json j;
  j["x0"] = to_json(r.x0);
  j["lower_bound"] = d.lower_bound;
  // Within the policy's horizon (the verifier's runs' length; null in files without it).
  j["horizon"] = r.horizon > 0 ? nlohmann::json(r.horizon) : nlohmann::json(nullptr);
  j["horizon_bound"] = r.horizon > 0 ? nlohmann::json(d.horizon_bound) : nlohmann::json(nullptr);
  j["cell"] = d.cell;
  j["dfa_state"] = d.dfa_state;
  j["layer"] = d.layer >= 0 ? nlohmann::json(d.layer + 1) : nlohmann::json(nullptr);  // 1-based as in the file
  j["input_index"] = d.input;
  if (r.input) j["input"] = to_json(*r.input);
  if (r.cell_center) j["cell_center"] = to_json(*r.cell_center);
  j["expected_steps"] = r.expected_steps ? nlohmann::json(*r.expected_steps) : nlohmann::json(nullptr);
  if (r.progress_slack > 0.0) j["progress_slack"] = r.progress_slack;
  return j;
}

}  // namespace mlsr
