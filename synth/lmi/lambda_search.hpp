// The one λ search of the λ-LMIs (SPEC §5): λ on the grid top·k/(N+1), k = 1 … N, then a
// golden section (golden_section.hpp) around the best grid point, between its neighbours.
//
// Inputs: `evaluate(λ)` solves one SDP at λ and returns a candidate with a `has_point` member;
// `value(c)` is the candidate's objective (smaller is better), read only when it has a point.
// Output: every evaluated candidate, those with a point first, each part by value (a stable
// sort: among equal values the earlier evaluation first). No point on the grid: the grid's
// candidates only, no refinement. The bracket is [λ_{k−1}, λ_{k+1}] (`grid_neighbours`, the
// grid relations) or [max(λ_k − step, 10⁻⁶), min(λ_k + step, 1 − 10⁻⁶)] (`clamped`, the
// invariant ellipsoid: λ stays strictly inside (0, 1)), each computed as its callers always did.
// Nothing here is a guarantee: callers re-check the candidates they use.
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

#include "synth/lmi/golden_section.hpp"

namespace mlsr {

enum class LambdaBracket { grid_neighbours, clamped };

struct LambdaGrid {
  double top = 1.0;         // λ ∈ (0, top): α² for a grid pair, 1 for a self-pair
  int points = 24;          // N ≥ 1
  int golden_iterations = 12;
  LambdaBracket bracket = LambdaBracket::grid_neighbours;
};

template <class Candidate, class Evaluate, class Value>
std::vector<Candidate> lambda_search(const LambdaGrid& grid, Evaluate&& evaluate, Value&& value) {
  const double step = grid.top / (grid.points + 1);
  std::vector<Candidate> candidates;
  int best = -1;  // the first point of the smallest value, 1-based grid index
  for (int k = 1; k <= grid.points; ++k) {
    candidates.push_back(evaluate(step * k));
    const Candidate& c = candidates.back();
    if (c.has_point && (best < 0 || value(c) < value(candidates[static_cast<std::size_t>(best - 1)]))) best = k;
  }
  if (best > 0) {
    double low = step * (best - 1), high = step * (best + 1);
    if (grid.bracket == LambdaBracket::clamped) {
      const double at = step * best;
      low = std::max(at - step, 1e-6);
      high = std::min(at + step, 1.0 - 1e-6);
    }
    golden_section_search(low, high, grid.golden_iterations, [&](double lambda) {
      candidates.push_back(evaluate(lambda));
      const Candidate& c = candidates.back();
      return c.has_point ? value(c) : std::numeric_limits<double>::infinity();
    });
  }
  std::stable_sort(candidates.begin(), candidates.end(), [&](const Candidate& a, const Candidate& b) {
    if (a.has_point != b.has_point) return a.has_point;
    return a.has_point && value(a) < value(b);
  });
  return candidates;
}

}  // namespace mlsr
