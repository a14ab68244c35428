// Which form of the abstraction to build (docs/abstraction-modes.md).
//
// exact:     sparse rows of exact Gaussian cell masses (abstraction.hpp);
// separable: the same kernel factorised per axis, for diagonal grid-frame A
//            (separable_abstraction.hpp) — same values, no N·Π w_d storage;
// snapped:   Π(Π(nominal) + noise), one convolution per sweep, any A, deviation
//            box [−g, g] (snapped_abstraction.hpp) — cheaper, looser.
// auto (the default) picks, by structure and estimated cost: exact, or separable
// when A is diagonal and it needs at most half the work or exact does not fit
// in memory, as long as that
// work per DP sweep is at most auto_work_limit multiply-adds, else snapped.
// Work per sweep, K = L × (active DFA states) value vectors:
//   exact N_inside·M·Π w_d·K, separable M·N·Σ w_d·K, snapped N_ext·Σ(2h_d+1)·K + N·M·K.
#pragma once

#include <cstdint>
#include <string>

#include "common/grid.hpp"
#include "common/model.hpp"
#include "common/problem.hpp"

namespace mlsr {

inline constexpr double auto_work_limit = 1e8;

struct AbstractionChoice {
  AbstractionMethod method = AbstractionMethod::exact;  // never automatic
  std::string reason;                                   // one line, for logs and reports
  double exact_work = 0, separable_work = 0, snapped_work = 0;  // per sweep (separable: 0 if not applicable)
};

const char* abstraction_method_name(AbstractionMethod method);

AbstractionChoice choose_abstraction_method(AbstractionMethod requested, const LinearModel& model, const Grid& grid,
                                            std::int64_t num_inputs, double tolerance, int value_vectors,
                                            std::int64_t memory_limit_bytes);

}  // namespace mlsr
