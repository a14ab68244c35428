// Figure "verification": the Monte-Carlo check (SPEC §8). Top: per initial
// state, the guaranteed lower bound and the empirical satisfaction frequency with
// its Clopper–Pearson interval (Bonferroni over all states) — for 1-D over x0,
// otherwise as empirical against bound with the diagonal (a state passes iff its
// interval reaches the bound: above or on the diagonal). Failed states in red.
// Bottom: per switch (i, j) the exit rate with its interval against δ_ij.
//
// Data: verification.dat: x0 (n columns: x0 or x0_1 …) · lower_bound · empirical ·
//         ci_low · ci_high · pass (1/0)
//       verification_exits.dat: pair (1-based running index) · from · to · delta ·
//         exit_rate · ci_low · ci_high · steps
#pragma once

#include <vector>

#include "plots/figure.hpp"
#include "plots/verification_data.hpp"

namespace mlsr::plots {

std::vector<DataTable> verification_chart_data(const VerificationData& v);
// suffix is inserted before ".dat" in the data file names (several measurement sets in one directory).
std::string verification_chart_script(const VerificationData& v, const std::string& suffix = "");
Figure verification_chart(const VerificationData& v);

}  // namespace mlsr::plots
