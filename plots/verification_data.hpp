// The verifier's measurements as the plots and the report need them: per
// initial state the bound, the empirical frequency and its Clopper–Pearson
// interval; per (i, j) the exit rate against δ_ij; a few recorded trajectories.
// From a VerifyResult in memory, or read from VERIFY.h5 (docs/verify-format.md).
// Throws Error (bad_input) for a file that is not an mlsr verify file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "verify/verifier.hpp"

namespace mlsr::plots {

struct TrajectoryPath {
  Eigen::MatrixXd x, x_hat;   // length × n, state frame
  std::vector<int> layer;     // 0-based, -1 at the final point
  int initial_state = -1;     // index into x0
  int outcome = 0;            // index into outcome_names
};

struct VerificationData {
  std::string problem_name;
  std::int64_t samples = 0;
  double confidence = 0.0;
  bool pass = false, states_pass = false, exits_pass = false, coupling_sound = false;
  Eigen::MatrixXd x0;  // m × n
  // lower_bound: the bound each state was judged against (the bound within checked_horizon steps,
  // or with checked_horizon 0 the bound on "eventually"; files written before: the latter).
  std::vector<double> lower_bound, empirical, ci_low, ci_high;
  std::int64_t checked_horizon = 0;
  std::vector<std::uint8_t> state_pass;
  // Steps to acceptance over the accepted runs (verify/steps_statistics.hpp): per initial state
  // the mean (NaN: none accepted) and the percentiles 0 … 100 (m × 101, −1: none accepted);
  // both empty for a file written before they were measured.
  std::vector<double> steps_mean;
  std::vector<std::int32_t> steps_quantiles;
  Eigen::MatrixXd delta, exit_rate, exit_ci_low, exit_ci_high, exit_steps;  // L × L
  std::vector<std::string> outcome_names;
  std::vector<TrajectoryPath> trajectories;
  double seconds = 0.0;
};

VerificationData verification_data(const PolicyTable& table, const VerifyResult& result);
VerificationData read_verification_file(const std::string& path);

}  // namespace mlsr::plots
