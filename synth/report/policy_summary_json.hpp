// The policy's headline (summarize_policy) under the names `mlsr synth --json` and
// `mlsr run --json` print: max_initial_lower_bound, mean_initial_lower_bound (over the cells
// inside X), and with x0 initial_state, bound_at_initial_state, threshold, threshold_met; the
// bound within the verifier's horizon (synth/dp/horizon_bound.hpp): horizon, horizon_sweeps and
// with x0 horizon_bound_at_initial_state (null without one).
#pragma once

#include <nlohmann/json.hpp>

#include "common/files/json_values.hpp"
#include "common/files/policy_table.hpp"

namespace mlsr {

inline void add_policy_summary(nlohmann::json& j, const PolicyTable& table, const PolicySummary& summary) {
  j["max_initial_lower_bound"] = summary.max_initial_lower_bound;
  j["mean_initial_lower_bound"] = summary.mean_initial_lower_bound;
  j["horizon"] = table.horizon > 0 ? nlohmann::json(table.horizon) : nlohmann::json(nullptr);
  j["horizon_sweeps"] = table.horizon > 0 ? nlohmann::json(table.horizon_sweeps) : nlohmann::json(nullptr);
  if (summary.at_initial_state) {
    j["initial_state"] = to_json(*table.initial_state);
    j["bound_at_initial_state"] = summary.at_initial_state->lower_bound;
    j["horizon_bound_at_initial_state"] =
        table.horizon > 0 ? nlohmann::json(summary.at_initial_state->horizon_bound) : nlohmann::json(nullptr);
    if (summary.threshold_met) {
      j["threshold"] = *table.threshold;
      j["threshold_met"] = *summary.threshold_met;
    }
  }
}

}  // namespace mlsr
