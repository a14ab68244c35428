// report.md of `mlsr run`: for each problem run, a summary (model, grid,
// formula, layers), the δ table, the headline bounds (maximum over cell
// centres, the bound at the problem's initial_state and its threshold
// verdict), the verification verdict, and links to the figures.
//
// The first line after the title is the overall verdict, exactly one of
//   "Verification: PASS (…)"  "Verification: FAIL (…)"  "Verification: not run (…)"
// (FAIL iff some problem's verification failed).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/gnuplot_driver.hpp"
#include "plots/verification_data.hpp"

namespace mlsr::plots {

struct RunRecord {
  std::string problem_path;
  std::string policy_file, verify_file;      // relative to the run directory ("" when not written)
  const PolicyTable* table = nullptr;
  const VerificationData* verification = nullptr;  // nullptr: not run
  bool delta_overridden = false;
  std::vector<std::string> warnings;
  double synthesis_seconds = 0.0;
  std::string relation_choice;  // shape or feedback "auto": what was chosen and why ("" otherwise)
};

// "PASS (…)", "FAIL (…)" or "not run (…)" for one record.
std::string verification_verdict(const RunRecord& record);
std::string run_report(const std::vector<RunRecord>& runs, const std::vector<RenderedFigure>& figures,
                       const std::vector<std::string>& notes);

}  // namespace mlsr::plots
