// Small syntheses assembled by hand for the DP tests (tests/unit/test_progress_policy.cpp,
// tests/unit/test_horizon_bound.cpp): the stages of synthesize with a given δ, random small
// problem texts, and an independent dense robust evaluation on the exact rows (plain loops).
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {

// The synthesis's stages by hand with a given δ (no similarity quantification: a chain's A = 1
// and the random problems' coarse cells have no invariant relation), the bound's DP with the
// synthesis's settings, and with slack > 0 the progress optimisation of the synthesis itself.
// The exact rows are kept beside the synthesis's own abstraction: the dense checks read them in every mode.
struct ManualSynthesis : Synthesis {
  Abstraction exact_rows;
};
ManualSynthesis manual_synthesis(const std::string& text, const Eigen::MatrixXd& delta, double slack);

inline Eigen::MatrixXd no_delta() { return Eigen::MatrixXd::Zero(1, 1); }

// What dense_value computes. optimise: the optimum over all (u, j) instead of the fixed policy.
// controller_values: the layer after a step is the controller's (the best k ≤ j present by these
// values, ties → lowest k) instead of the best by the iterate. sweeps: exactly this many sweeps
// from 0 (the value within that many steps); −1: until a sweep changes less than 1e-14.
// undecided: instead of the value, the worst-case probability that a run is still undecided
// (from 1, the maximum over Q⁺, 0 at accepting and sink states, no cost; synth/dp/horizon_bound.hpp).
struct DenseEvaluation {
  bool optimise = false;
  const std::vector<double>* controller_values = nullptr;
  std::int64_t sweeps = -1;
  bool undecided = false;
};

// Independent robust evaluation on the exact abstraction (plain loops, cost δ_ij alone, from
// V ≡ 0): of the fixed policy (input, next_layer), or the optimum — with sweeps −1 the least
// fixed points of T_δ^μ and T_δ.
std::vector<double> dense_value(const ManualSynthesis& s, const std::vector<std::int32_t>& input,
                                const std::vector<std::int32_t>& next_layer, const DenseEvaluation& how);

// Small random problems (1-D and 2-D, one or two layers, optimised and fixed switching) over
// the regions p1, p2, p3, exact mode, synthesis tolerance 1e-11.
std::string random_text(std::mt19937_64& rng, int dim, const std::string& formula, int layers, bool fixed, double slack);

}  // namespace mlsr
