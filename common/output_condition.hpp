// Condition 1 of a relation R = {(x̂, x) : ‖x − x̂‖_D ≤ ε} (SPEC §5), checked on files read
// back (the policy's /layers/D, /reduction/D): D symmetric positive definite and
// CᵀC ⪯ D, i.e. λ_max(CᵀC, D) = ‖L⁻¹Cᵀ‖₂² ≤ 1 with D = L Lᵀ, up to a relative 1e-9
// for the rounding of that computation (the writer's D passed ≤ 1 + 1e-12).
//
// The synthesis computes the same λ_max with synth's output_condition_ratio
// (synth/similarity.hpp); common/ may not include synth/, so the readers use this one
// (issue #26: the relation type that owns the rule is to call one implementation).
#pragma once

#include <string>

#include <Eigen/Dense>

namespace mlsr {

// "" when D is a valid weighting matrix for outputs C; otherwise what fails, as a phrase
// ("is not symmetric positive definite", "violates CᵀC ⪯ D: λ_max(CᵀC, D) = 1.5").
std::string output_condition_violation(const Eigen::MatrixXd& C, const Eigen::MatrixXd& D);

}  // namespace mlsr
