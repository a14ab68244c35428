// Golden-section search of a scalar function on [low, high] (the local λ refinement
// of the LMI searches, SPEC §5). Evaluates `evaluate(x)` at the two interior points,
// then once per iteration, always keeping the better side (ties keep the lower one).
// Only the caller's record of its evaluations matters: every candidate a search
// reports is re-checked by the caller, so the search itself carries no soundness claim.
#pragma once

#include <cmath>

namespace mlsr {

template <class Evaluate>
void golden_section_search(double low, double high, int iterations, Evaluate&& evaluate) {
  const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = high - golden * (high - low), x2 = low + golden * (high - low);
  double f1 = evaluate(x1), f2 = evaluate(x2);
  for (int iteration = 0; iteration < iterations; ++iteration) {
    if (f1 <= f2) {
      high = x2;
      x2 = x1;
      f2 = f1;
      x1 = high - golden * (high - low);
      f1 = evaluate(x1);
    } else {
      low = x1;
      x1 = x2;
      f1 = f2;
      x2 = low + golden * (high - low);
      f2 = evaluate(x2);
    }
  }
}

}  // namespace mlsr
