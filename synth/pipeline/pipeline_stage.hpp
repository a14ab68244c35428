// What every stage of the synthesis pipeline (synthesis.hpp) shares: the clock its timings
// (SynthesisTimings) are taken with, and the memory limit the stages check against
// (options.memory_limit_bytes, or default_memory_limit_bytes() when that is 0). Internal to
// synth/pipeline/.
#pragma once

#include <chrono>
#include <cstdint>

#include "common/core/memory.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr::pipeline {

using Clock = std::chrono::steady_clock;
inline double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

inline std::int64_t memory_limit(const SynthesisOptions& options) {
  return options.memory_limit_bytes > 0 ? options.memory_limit_bytes : default_memory_limit_bytes();
}

}  // namespace mlsr::pipeline
