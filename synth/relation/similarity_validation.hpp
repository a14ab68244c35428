// The input checks of the grid relations (SPEC §5): what quantify_pair, compute_weighting_matrix
// and the box and interface pairs require of A, Bw, C, the cell widths, λ's grid and D before
// any SDP is built. Each throws mlsr::Error naming the offending size or value; none changes
// anything. validate_similarity_input (similarity.hpp) is these plus the layers' ε.
#pragma once

#include <string>

#include <Eigen/Dense>

#include "synth/relation/similarity.hpp"

namespace mlsr {

// A, Bw, C, cell widths and lambda_grid: sizes, finite entries, g ≥ 0, at least one noise column.
void validate_similarity_system(const SimilarityInput& system);

// D for this system: n×n, finite, and weighting_matrix_defect (common/spec/relation.hpp) none.
void validate_weighting_matrix(const SimilarityInput& system, const Eigen::MatrixXd& D);

// ε > 0 and finite (what names it in the message: "epsilon must be finite and > 0, got …").
void validate_epsilon(double epsilon);

// A number as the similarity's messages print it (6 significant digits).
std::string similarity_text(double value);

}  // namespace mlsr
