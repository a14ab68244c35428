// The progress optimisation as a stage of the synthesis (issue #28; docs/solver.md, "Steps to
// acceptance"): synth/dp/progress_policy.hpp's algorithm on a synthesis's own model, and the
// decision whether its re-evaluated policy replaces the DP's.
#pragma once

#include "synth/dp/progress_policy.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// progress_policy on s seen as the DP's model (dp_model_of), with s's layers and bound s.dp.
ProgressChoice progress_policy_on(const Synthesis& s, const ProgressSettings& settings);
// After the bound's DP of a one-process synthesis (s.dp certified, its interval check done):
// progress_policy with slack η, then the new policy's robust value by evaluate_robust_policy
// with the DP's settings `dp` (no interval check), together within the bound's own sweeps B
// (the steps ≤ max(64, ⌈B/2⌉), the re-evaluation ≤ max(32, what they left)). When the
// re-evaluation is certified and nowhere below its start V − 2η·S (less dp.tolerance), s.dp then
// holds the new policy and its re-evaluated values (the bound; the gap against the same upper
// values) and s.progress.applied is set; otherwise s.dp is left as it was (the bound's own
// policy, bit for bit) with a warning. s.progress: what was done (sweeps also when not applied).
// Warnings in s.warnings when the steps or the evaluation did not settle.
void apply_progress_optimisation(Synthesis& s, const RobustDpSettings& dp, double slack);

}  // namespace mlsr
