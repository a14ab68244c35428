#include "synth/synthesis_dp.hpp"

#include <variant>

namespace mlsr {

RobustDpResult solve_robust_dp(const Synthesis& s, const LayerStructure& layers, const RobustDpSettings& settings) {
  return std::visit(
      [&](const auto& abstraction) {
        return robust_dynamic_program(abstraction, s.dfa, s.successors, s.delta, layers, settings);
      },
      s.abstraction);
}

}  // namespace mlsr
