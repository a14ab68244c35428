// The report of `mlsr query` and of mlsr.Policy.query (docs/python.md): for one initial state
// the guaranteed bound (eventually and within the policy's horizon), the cell, the DFA state
// q̄0, the layer (1-based, as in the file), the first input and the expected steps to a decision
// on the abstraction when the file records them (SPEC §6, §11). One struct, one JSON.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "common/files/policy_table.hpp"

namespace mlsr {

struct QueryReport {
  Eigen::VectorXd x0;
  InitialDecision decision;
  std::int64_t horizon = 0;  // the policy's (0: the file states none)
  std::optional<Eigen::VectorXd> input, cell_center;  // when there is an input, a cell
  bool accepting = false, sink = false;               // q̄0 (when x0 is in a cell)
  // The expected steps until the run is decided under the stored policy on the abstraction (the
  // policy file's /policy/expected_steps, docs/solver.md): none when not recorded, not started,
  // or undecided (+inf); 0 when q̄0 already accepts. steps_text says which, for the text output.
  std::optional<double> expected_steps;
  std::string steps_text;
  double progress_slack = 0.0;
};

// x0 in the state frame; an Error when its dimension is not the policy's.
QueryReport query_report(const PolicyTable& table, const Eigen::VectorXd& x0);

nlohmann::json to_json(const QueryReport& report);

}  // namespace mlsr
