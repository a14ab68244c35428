// Figures for 2-D problems: "bound_map_<name>", the guaranteed lower bound from
// x0 = x̂ as a heat map with the regions outlined and, when measurements are
// given, the recorded sample trajectories (real state x) on top; and
// "policy_map_<name>", the layer runs start in (background) with the first
// abstract input û as arrows (on every k-th cell, at most ~24 per axis).
//
// Data: bound_map_<name>.dat: x1 · x2 · lower_bound (NaN outside X) — one block per
//         value of the first grid axis;
//       bound_map_<name>_regions.dat: region (1-based) · x1 · x2 — closed polygons, one block each;
//       bound_map_<name>_trajectories.dat: trajectory (1-based) · t · x1 · x2 · xhat1 · xhat2 · layer
//         (1-based; 0 at the end) — one block per trajectory (only with measurements);
//       policy_map_<name>_layer.dat: x1 · x2 · start_layer (1-based; NaN: none, or the bound is 0);
//       policy_map_<name>_arrows.dat: x1 · x2 · u1 · u2 (û at the start, first two input coordinates) ·
//         dx1 · dx2 (the arrow: û scaled so the longest has 0.8 of the arrow spacing).
// Throws Error (bad_input) unless the policy is 2-D.
#pragma once

#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/figure.hpp"
#include "plots/verification_data.hpp"

namespace mlsr::plots {

std::vector<DataTable> bound_map_data(const PolicyTable& table, const VerificationData* verification);
std::string bound_map_script(const PolicyTable& table, const VerificationData* verification);
Figure bound_map(const PolicyTable& table, const VerificationData* verification);

std::vector<DataTable> policy_map_data(const PolicyTable& table);
std::string policy_map_script(const PolicyTable& table);
Figure policy_map(const PolicyTable& table);

}  // namespace mlsr::plots
