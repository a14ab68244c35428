// A PolicyTable seen in the user's coordinates, as the charts need it.
//
// Cell centres in the state frame (x = R z), the regions' pre-images in the
// state space (an interval in 1-D, a polygon in 2-D, when the state-frame
// output map C R is square and invertible; otherwise none), the legend label
// of a policy and the chart-facing summary of the active DFA states.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/files/policy_table.hpp"

namespace mlsr::plots {

// Centre of cell k in the state frame.
Eigen::VectorXd state_center(const PolicyTable& table, std::int64_t cell);

struct RegionShape {
  std::string name;
  std::vector<Eigen::VectorXd> corners;  // 1-D: {lower, upper}; 2-D: polygon (not closed)
};
// The pre-image {x : C x ∈ region} of every region, when it can be drawn (see above); with a
// reduction {x_r : C_r x_r + Cc ∈ region} (the output offset Cc of SPEC §12).
std::vector<RegionShape> region_shapes(const PolicyTable& table);

// "name (ε = 0.5, 0.1984)" plus ", fixed switching" when the switching is fixed.
std::string policy_label(const PolicyTable& table);

// The DFA states that are active (neither accepting nor a sink), in order.
std::vector<int> active_states(const PolicyTable& table);

// The DFA state most charts show: q̄0 at the most cells whose q̄0 is active
// (the state in which runs start), else the first active state; -1 when none.
int main_state(const PolicyTable& table);

// True when the grid axes are the state axes (frame = identity), so that the
// cells form a regular image in the state frame.
bool axis_aligned(const PolicyTable& table);

}  // namespace mlsr::plots
