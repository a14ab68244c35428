// Figure "bounds" (paper Fig. 4): the guaranteed lower bound on the satisfaction
// probability from x0 = x̂ (every cell centre inside X) for several policies of
// 1-D problems in one chart, with the regions shaded.
//
// Data: bounds_<k>.dat (k = 1, 2, … in the order given) with columns
//   x0 (state frame) · lower_bound (/result/initial_lower_bound) ·
//   layer (the layer attaining it, 1-based; 0: none) · dfa_state (q̄0, 0-based)
// and bounds_regions.dat: region (1-based, in /regions/names order) · lower · upper
// (the region's pre-image in the state space).
// Throws Error (bad_input) when a policy is not 1-D or none is given.
#pragma once

#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/figure.hpp"

namespace mlsr::plots {

std::vector<DataTable> bound_chart_data(const std::vector<const PolicyTable*>& policies);
std::string bound_chart_script(const std::vector<const PolicyTable*>& policies);
Figure bound_chart(const std::vector<const PolicyTable*>& policies);

}  // namespace mlsr::plots
