#include "synth/pipeline/synthesis_dp.hpp"

namespace mlsr {

DpModel dp_model_of(const Synthesis& s) { return DpModel{&s.abstraction, &s.dfa, &s.successors, &s.delta}; }

RobustDpResult solve_robust_dp(const Synthesis& s, const LayerStructure& layers, const RobustDpSettings& settings) {
  return solve_robust_dp(dp_model_of(s), layers, settings);
}

}  // namespace mlsr
