// A small semidefinite-programming interface: minimise a linear objective
// subject to block-diagonal linear matrix inequalities (SPEC §5 needs nothing
// more). Implemented with CSDP in sdp_solver.cpp, the only file that includes
// CSDP headers, so that the solver can be swapped.
//
// Problem:   minimise  objectiveᵀ y   over y ∈ ℝ^num_variables
//            subject to, for every block b,
//                G_b(y) = constant_b + Σ_k y_k · coefficient_bk  ⪰ 0.
// Inputs: symmetric matrices (only the upper triangle is read); every
// variable should appear in at least one block.
// Output: a status and, when the solver returned a point, that point. The
// status is the solver's claim only — callers re-check the point themselves
// (see similarity_check.hpp); nothing here is a guarantee.
// Thread safety: calls are serialised internally (CSDP keeps global state).
// Side effects: none — CSDP's parameters are supplied by mlsr (printlevel 0),
// never read from ./param.csdp, and nothing is printed.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

namespace mlsr {

struct LmiBlock {
  Eigen::MatrixXd constant;                              // s×s, symmetric
  std::vector<std::pair<int, Eigen::MatrixXd>> terms;    // (variable index, s×s symmetric)
};

struct SdpProblem {
  int num_variables = 0;
  Eigen::VectorXd objective;     // size num_variables
  std::vector<LmiBlock> blocks;  // ≥ 1
};

enum class SdpStatus {
  solved,      // converged to the requested accuracy
  inaccurate,  // a point was returned but full accuracy was not reached
  infeasible,  // the solver found a certificate that no y satisfies the LMIs
  unbounded,   // the objective is unbounded below
  failed,      // no usable point (iteration limit, numerical breakdown)
};

std::string to_string(SdpStatus status);

struct SdpSolution {
  SdpStatus status = SdpStatus::failed;
  Eigen::VectorXd y;        // the returned point (size num_variables) unless failed
  double objective = 0.0;   // objectiveᵀ y
  int solver_code = -1;     // the backend's raw return code, for messages
};

struct SdpOptions {
  double tolerance = 1e-8;  // relative feasibility / gap tolerance
  int max_iterations = 100;
};

// Throws mlsr::Error for malformed input (sizes, non-finite entries).
SdpSolution solve_sdp(const SdpProblem& problem, const SdpOptions& options = {});

}  // namespace mlsr
