// The back-off margins μ of every relation SDP (normalised units) and the one way they are
// climbed. An SDP is solved with its LMIs shifted by μ I (λ-LMI, SPEC §5) or its LP rows by μ
// (boxes, SPEC §15) so that the solver's inaccuracy stays inside the feasible set; the point is
// then re-checked in exact terms by the caller, and when the re-check fails the next, larger μ
// leaves more room (at the cost of a slightly larger radius).
//
// certify_on_ladder: the best `checked` candidates of a λ search (made at margin_ladder[0],
// best first, those without a point last) are handed to `certify` as they are; then, margin by
// margin, each is re-solved at its own λ by `solve_at(λ, μ)` and handed to `certify` again.
// Returns true at the first candidate `certify` accepts. Nothing here is a guarantee: `certify`
// is the caller's exact re-check.
// backed_off_radius: the same back-off on the radius r of a grid pair (ellipsoid and box).
#pragma once

#include <cstddef>
#include <vector>

namespace mlsr {

inline constexpr double margin_ladder[] = {1e-9, 1e-7, 1e-5, 1e-3};

// The radius r a relation reports for the exact input bound of its gain: enlarged by 10⁻⁶
// relative and 10⁻⁹ absolute so that its re-check passes despite rounding (a larger r only
// enlarges δ, so δ stays a valid bound).
inline double backed_off_radius(double exact) { return exact * (1.0 + 1e-6) + 1e-9; }

template <class Candidate, class SolveAt, class Certify>
bool certify_on_ladder(const std::vector<Candidate>& candidates, std::size_t checked, SolveAt&& solve_at,
                       Certify&& certify) {
  for (const double margin : margin_ladder)
    for (std::size_t c = 0; c < candidates.size() && c < checked; ++c) {
      if (!candidates[c].has_point) break;
      if (margin == margin_ladder[0]) {
        if (certify(candidates[c])) return true;
        continue;
      }
      if (certify(solve_at(candidates[c].lambda, margin))) return true;
    }
  return false;
}

}  // namespace mlsr
