// `mlsr query POLICY.h5 --x0 X [--json]`: the guaranteed bound, the layer, the
// DFA state q̄0, the first input and the expected steps to a decision on the abstraction
// (when recorded) for one initial state (SPEC §6, §11).
#include <cmath>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/json_util.hpp"
#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"

namespace mlsr::cli {

void add_query_command(CLI::App& app, int& exit_code) {
  struct Options {
    std::string policy;
    std::vector<double> x0;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand("query", "Bound, layer, DFA state and first input for one initial state");
  sub->add_option("POLICY", o->policy, "policy file written by mlsr synth")->required();
  sub->add_option("--x0", o->x0, "initial state (state frame), e.g. --x0 -8 or --x0 1,2")
      ->required()->delimiter(',');
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  sub->callback([o, &exit_code] {
    const PolicyTable t = read_policy_file(o->policy);
    if (static_cast<int>(o->x0.size()) != t.user_state_dim()) {
      std::ostringstream m;
      m << "--x0 has " << o->x0.size() << " entries; expected " << t.user_state_dim() << " (state dimension)";
      throw Error(m.str());
    }
    const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(o->x0.data(), static_cast<Eigen::Index>(o->x0.size()));
    const InitialDecision d = initial_decision(t, x0);
    nlohmann::json j;
    j["x0"] = to_json(x0);
    j["lower_bound"] = d.lower_bound;
    // Within the policy's horizon (the verifier's runs' length; null in files without it).
    j["horizon"] = t.horizon > 0 ? nlohmann::json(t.horizon) : nlohmann::json(nullptr);
    j["horizon_bound"] = t.horizon > 0 ? nlohmann::json(d.horizon_bound) : nlohmann::json(nullptr);
    j["cell"] = d.cell;
    j["dfa_state"] = d.dfa_state;
    j["layer"] = d.layer >= 0 ? nlohmann::json(d.layer + 1) : nlohmann::json(nullptr);  // 1-based as in the file
    j["input_index"] = d.input;
    if (d.input >= 0) j["input"] = to_json(Eigen::VectorXd(t.inputs.row(d.input).transpose()));
    if (d.cell >= 0) j["cell_center"] = to_json(Eigen::VectorXd(t.frame * t.centers.row(d.cell).transpose()));
    // The expected steps until the run is decided under the stored policy on the abstraction (the
    // policy file's /policy/expected_steps, docs/solver.md; null when not recorded, not started, or
    // undecided: +inf). 0 when q̄0 already accepts.
    std::string steps_text = "not recorded (progress_slack = 0 or not applied, or an older or distributed synthesis)";
    j["expected_steps"] = nullptr;
    if (!t.expected_steps.empty() && d.cell >= 0 && d.dfa_state >= 0) {
      if (t.dfa.accepting[static_cast<size_t>(d.dfa_state)]) {
        j["expected_steps"] = 0.0;
        steps_text = "0 (accepting)";
      } else if (d.layer >= 0) {
        const double steps = t.expected_steps[static_cast<size_t>(t.index(d.layer, d.dfa_state, d.cell))];
        if (std::isfinite(steps)) j["expected_steps"] = steps;
        steps_text = std::isfinite(steps) ? std::to_string(steps) : "unbounded (the policy may never decide from here)";
      } else {
        steps_text = "none (no layer applies)";
      }
    }
    if (t.progress_slack > 0.0) j["progress_slack"] = t.progress_slack;
    if (o->json) {
      std::cout << j.dump(2) << "\n";
    } else if (d.cell < 0) {
      std::cout << "x0 lies outside X: lower bound 0\n";
    } else {
      std::cout << "lower bound  " << d.lower_bound << " (eventually)\n";
      if (t.horizon > 0) std::cout << "             " << d.horizon_bound << " within " << t.horizon << " steps\n";
      std::cout << "cell         " << d.cell << " centred at " << j["cell_center"].dump() << "\n"
                << "DFA state    " << d.dfa_state
                << (t.dfa.accepting[static_cast<size_t>(d.dfa_state)] ? " (accepting)"
                    : t.dfa.sink[static_cast<size_t>(d.dfa_state)]    ? " (sink)" : "") << "\n"
                << "layer        " << (d.layer >= 0 ? std::to_string(d.layer + 1) : std::string("none")) << "\n"
                << "first input  " << (d.input >= 0 ? j["input"].dump() : std::string("none")) << "\n"
                << "expected steps " << steps_text << "\n";
    }
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
