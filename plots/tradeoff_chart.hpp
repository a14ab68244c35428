// Figure "tradeoff": the ε–δ trade-off of the similarity quantification (SPEC §5):
// δ of a single layer with precision ε (the self-pair δ_11(ε), from the sweep),
// with the layers of a policy marked: (ε_i, δ_ii) and, for i < j, (ε_j, δ_ij).
//
// Data: tradeoff.dat: epsilon · delta · feasible (1/0) · r   (sorted by ε)
//       tradeoff_layers.dat: epsilon · delta · from · to (1-based) — the policy's pairs
//       (empty when no policy is given).
#pragma once

#include <vector>

#include "common/files/policy_table.hpp"
#include "plots/figure.hpp"
#include "plots/sweep_data.hpp"

namespace mlsr::plots {

std::vector<DataTable> tradeoff_chart_data(const std::vector<SweepRow>& sweep, const PolicyTable* policy);
std::string tradeoff_chart_script(const std::vector<SweepRow>& sweep, const PolicyTable* policy);
Figure tradeoff_chart(const std::vector<SweepRow>& sweep, const PolicyTable* policy);

}  // namespace mlsr::plots
