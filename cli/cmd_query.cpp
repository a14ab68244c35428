// `mlsr query POLICY.h5 --x0 X [--json]`: the guaranteed bound, the layer, the
// DFA state q̄0, the first input and the expected steps to a decision on the abstraction
// (when recorded) for one initial state (SPEC §6, §11).
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/files/policy_table.hpp"
#include "synth/report/query_report.hpp"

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
    const QueryReport r =
        query_report(t, Eigen::Map<const Eigen::VectorXd>(o->x0.data(), static_cast<Eigen::Index>(o->x0.size())));
    const InitialDecision& d = r.decision;
    const nlohmann::json j = to_json(r);
    if (o->json) {
      std::cout << j.dump(2) << "\n";
    } else if (d.cell < 0) {
      std::cout << "x0 lies outside X: lower bound 0\n";
    } else {
      std::cout << "lower bound  " << d.lower_bound << " (eventually)\n";
      if (t.horizon > 0) std::cout << "             " << d.horizon_bound << " within " << t.horizon << " steps\n";
      std::cout << "cell         " << d.cell << " centred at " << j["cell_center"].dump() << "\n"
                << "DFA state    " << d.dfa_state << (r.accepting ? " (accepting)" : r.sink ? " (sink)" : "") << "\n"
                << "layer        " << (d.layer >= 0 ? std::to_string(d.layer + 1) : std::string("none")) << "\n"
                << "first input  " << (d.input >= 0 ? j["input"].dump() : std::string("none")) << "\n"
                << "expected steps " << r.steps_text << "\n";
    }
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
