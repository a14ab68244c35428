// The product the robust DP works on, whichever abstraction mode was built: the abstraction, the
// DFA, the ε-successors of each layer and δ (SPEC §6). A view (pointers, not owned) so that the DP's
// algorithms take one argument instead of a synthesis: synth/pipeline/ builds it from its
// Synthesis (dp_model_of), and dp/ never sees the pipeline. One visit of the mode here, so that
// a new mode is one more alternative of BuiltAbstraction and nothing else.
#pragma once

#include <cstdint>
#include <variant>
#include <vector>

#include <Eigen/Dense>

#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "synth/dp/built_abstraction.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/progress_policy.hpp"
#include "synth/dp/robust_dp.hpp"

namespace mlsr {

struct DpModel {
  const BuiltAbstraction* abstraction = nullptr;
  const Dfa* dfa = nullptr;
  const std::vector<EpsilonSuccessors>* successors = nullptr;  // per layer
  const Eigen::MatrixXd* delta = nullptr;                      // δ_ij, L × L
};

// robust_dynamic_program (synth/dp/robust_dp.hpp) on the model's abstraction, for `layers` (the
// whole structure, or a slab's cut of it in a distributed run).
inline RobustDpResult solve_robust_dp(const DpModel& m, const LayerStructure& layers, const RobustDpSettings& settings) {
  return std::visit(
      [&](const auto& abstraction) {
        return robust_dynamic_program(abstraction, *m.dfa, *m.successors, *m.delta, layers, settings);
      },
      *m.abstraction);
}

// evaluate_robust_policy of `policy` on the model's abstraction, with the cost δ given here
// (the model's own, or none: the horizon bound's undecided probability).
inline RobustDpResult evaluate_policy(const DpModel& m, const LayerStructure& layers, const Eigen::MatrixXd& delta,
                                      const RobustDpSettings& settings, const FixedPolicy& policy) {
  return std::visit(
      [&](const auto& abstraction) {
        return evaluate_robust_policy(abstraction, *m.dfa, *m.successors, delta, layers, settings, policy);
      },
      *m.abstraction);
}

// progress_policy (synth/dp/progress_policy.hpp) on the model's abstraction with the model's δ,
// for the bound `bound` of the DP on `layers`; `inside` the grid's inside flags per cell.
inline ProgressChoice progress_policy(const DpModel& m, const LayerStructure& layers,
                                      const std::vector<std::uint8_t>& inside, const RobustDpResult& bound,
                                      const ProgressSettings& settings) {
  return std::visit(
      [&](const auto& abstraction) {
        return progress_policy(abstraction, *m.dfa, *m.successors, *m.delta, layers, inside, bound, settings);
      },
      *m.abstraction);
}

}  // namespace mlsr
