// The report of `mlsr synth` and of mlsr.synthesize's Policy.report (docs/python.md): the
// solver's figures, the stages' times, the abstraction, δ and the reduction, the progress
// optimisation, the policy's headline bounds and the run's resources. One struct, one JSON:
// the command line prints to_json(SynthReport) and Python converts it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/files/policy_table.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// Views of a finished synthesis and its policy table (both must outlive the report) and what the
// caller measured around it.
struct SynthReport {
  const Synthesis* synthesis = nullptr;
  const PolicyTable* table = nullptr;
  std::string output;                            // the policy file written ("" when none)
  std::vector<std::int64_t> peak_memory_by_process;  // resident peaks; the first is this process's
  int threads = 1;
  int processes = 1;
};

nlohmann::json to_json(const SynthReport& report);

}  // namespace mlsr
