#include "verify/verify_report.hpp"

#include "common/files/json_values.hpp"

namespace mlsr {
namespace {

// Per initial state: x0, bound, empirical rate, interval, verdict and steps to acceptance.
void add_initial_states_json(nlohmann::json& j, const VerifyResult& r) {
  nlohmann::json x0 = nlohmann::json::array(), bound = x0, within = x0, checked = x0, empirical = x0, low = x0, high = x0,
                 pass = x0, failed = x0;
  for (size_t s = 0; s < r.states.size(); ++s) {
    const InitialStateResult& st = r.states[s];
    x0.push_back(to_json(st.x0));
    bound.push_back(st.lower_bound);
    within.push_back(st.horizon_bound);
    checked.push_back(st.checked_bound);
    empirical.push_back(st.empirical);
    low.push_back(st.interval.low);
    high.push_back(st.interval.high);
    pass.push_back(st.pass);
    if (!st.pass) failed.push_back(s);
  }
  j["initial_states"] = x0;
  j["lower_bound"] = bound;
  // The bound within the policy's horizon and the bound the runs were judged against (checked_horizon
  // steps; 0: the bound on "eventually", for older files or runs shorter than the policy's horizon).
  j["horizon_bound"] = within;
  j["checked_bound"] = checked;
  j["checked_horizon"] = r.checked_horizon;
  j["empirical"] = empirical;
  j["ci_low"] = low;
  j["ci_high"] = high;
  j["state_pass"] = pass;
  j["failed_states"] = failed;
  // Steps to acceptance over the accepted runs, per initial state (null when none was accepted).
  nlohmann::json steps_to_accept = nlohmann::json::array();
  for (const InitialStateResult& st : r.states)
    steps_to_accept.push_back(st.steps.count == 0 ? nlohmann::json(nullptr)
                                                  : nlohmann::json{{"mean", st.steps.mean},
                                                                   {"p50", st.steps.p50()},
                                                                   {"p95", st.steps.p95()},
                                                                   {"runs", st.steps.count}});
  j["steps_to_accept"] = steps_to_accept;
}

// The exit rates per pair of layers (and the reduction's) against δ.
void add_exits_json(nlohmann::json& j, const VerifyResult& r, int L) {
  j["delta"] = to_json(r.delta);
  j["exit_rate"] = to_json(r.exit_rate);
  if (r.reduced)
    j["reduction"] = {{"delta", r.reduction_delta},
                      {"exit_rate", r.reduction_exit_rate},
                      {"exit_ci_low", r.reduction_ci_low},
                      {"exit_ci_high", r.reduction_ci_high},
                      {"steps", r.exits.reduction_steps},
                      {"exits", r.exits.reduction_exits},
                      {"exits_with_truncation_held", r.exits.reduction_truncated_exits},
                      {"clamped_inputs_in_relation", r.exits.reduction_clamped},
                      {"max_ratio", r.exits.reduction_max_ratio},
                      {"pass", r.reduction_exit_pass && r.reduction_sound}};
  j["exit_ci_low"] = to_json(r.exit_ci_low);
  j["exit_ci_high"] = to_json(r.exit_ci_high);
  nlohmann::json steps = nlohmann::json::array(), exits = steps, coupled = steps;
  for (int a = 0; a < L; ++a) {
    nlohmann::json rs = nlohmann::json::array(), re = rs, rc = rs;
    for (int b = 0; b < L; ++b) {
      const auto k = static_cast<size_t>(a * L + b);
      rs.push_back(r.exits.steps[k]);
      re.push_back(r.exits.exits[k]);
      rc.push_back(r.exits.coupled_exits[k]);
    }
    steps.push_back(rs);
    exits.push_back(re);
    coupled.push_back(rc);
  }
  j["exit_steps"] = steps;
  j["exit_counts"] = exits;
  j["coupled_exits"] = coupled;
}

}  // namespace

nlohmann::json to_json(const VerifyReport& report) {
  const VerifyResult& r = *report.result;
  const VerifyOptions& options = *report.options;
  const std::string& output = report.output;
  const int L = report.table->num_layers();
  nlohmann::json j;
  j["pass"] = r.pass;
  j["states_pass"] = r.states_pass;
  j["exits_pass"] = r.exits_pass;
  j["coupling_sound"] = r.coupling_sound;
  j["samples"] = options.samples;
  j["seed"] = options.seed;
  j["horizon"] = options.horizon;
  j["confidence"] = options.confidence;
  j["threads"] = r.threads;
  j["seconds"] = r.seconds;
  j["total_steps"] = r.exits.total_steps;
  j["input_violations"] = r.exits.input_violations;  // applied inputs outside U in relation (must be 0)
  j["inputs_clamped"] = r.exits.inputs_clamped;
  j["inputs_sound"] = r.inputs_sound;
  if (!output.empty()) j["output"] = output;
  add_initial_states_json(j, r);
  add_exits_json(j, r, L);
  return j;
}

}  // namespace mlsr
