// Figure "switching_<name>" (paper Fig. 1): the switching strategy of one policy
// in the DFA state where runs start (main_state): per cell, the layer a run
// starts in from x0 = x̂ and, for every layer i present there, the layer j it
// switches to (s_ij) and the abstract input û it applies.
//
// Data (1-D): switching_<name>.dat, one row per cell inside X, columns
//   x (state frame) · start_layer (1-based; 0: none) ·
//   then per layer i: next_from_<i> (1-based; 0: layer absent or no action) · input_from_<i> (û, NaN when absent) ·
//   value_from_<i> (V(x̂, q, i); NaN when absent)
// Data (2-D): the same columns with x1 x2 first (input_from_<i> is the first input coordinate),
// one block per row of the grid's first axis (gnuplot image order).
// Throws Error (bad_input) for state dimensions other than 1 and 2.
#pragma once

#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/figure.hpp"

namespace mlsr::plots {

std::vector<DataTable> switching_chart_data(const PolicyTable& table);
std::string switching_chart_script(const PolicyTable& table);
Figure switching_chart(const PolicyTable& table);

}  // namespace mlsr::plots
