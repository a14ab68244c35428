// The report of `mlsr verify` and of mlsr.verify (docs/python.md): the verdicts, the settings
// the runs used, per initial state the bound, the measured frequency, its Clopper–Pearson
// interval and the steps to acceptance, and per pair of layers (and R_r) the exit rates against
// δ (SPEC §8). One struct, one JSON: the command line prints to_json(VerifyReport) and Python
// converts it (verify/ is below synth/, so this report lives here and not in synth/report/).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "common/files/policy_table.hpp"
#include "verify/verifier.hpp"

namespace mlsr {

// Views of the policy, the options the runs used and their result (all must outlive the report).
struct VerifyReport {
  const PolicyTable* table = nullptr;
  const VerifyOptions* options = nullptr;
  const VerifyResult* result = nullptr;
  std::string output;  // the measurements' file written ("" when none)
};

nlohmann::json to_json(const VerifyReport& report);

}  // namespace mlsr
