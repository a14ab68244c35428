// JSON conversions of Eigen types and of the policy summary shared by the subcommands.
#pragma once

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "common/files/policy_table.hpp"

namespace mlsr::cli {

inline nlohmann::json to_json(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

inline nlohmann::json to_json(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

// The policy's headline (summarize_policy) under the names `mlsr synth --json` and
// `mlsr run --json` print: max_initial_lower_bound, mean_initial_lower_bound (over the cells
// inside X), and with x0 initial_state,
// bound_at_initial_state, threshold, threshold_met; the bound within the verifier's horizon
// (synth/dp/horizon_bound.hpp): horizon, horizon_sweeps and with x0 horizon_bound_at_initial_state
// (null without one).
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

}  // namespace mlsr::cli
