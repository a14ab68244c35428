// Figure "steps_to_accept": per initial state, the cumulative distribution of the number of
// steps until the DFA accepted, over the accepted runs of the verifier (issue #28,
// verify/steps_statistics.hpp), drawn from the percentiles 0 … 100 as a staircase: the
// fraction of accepted runs (y) that took at most x steps. At most `most_states` initial
// states with accepted runs are drawn, spread evenly over them; the legend gives each one's
// x0, mean and 95th percentile.
//
// Data: steps_to_accept.dat: fraction (k/100) · one column per drawn initial state (the
//         k-th percentile of its steps).
// Returns no figure (std::nullopt) when the measurements have no steps (an older VERIFY.h5)
// or no initial state had an accepted run.
#pragma once

#include <optional>
#include <string>

#include "plots/figure.hpp"
#include "plots/verification_data.hpp"

namespace mlsr::plots {

std::optional<Figure> steps_chart(const VerificationData& v, const std::string& suffix = "", int most_states = 8);

}  // namespace mlsr::plots
