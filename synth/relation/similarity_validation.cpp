// The grid relations' input checks. See similarity_validation.hpp.
#include "synth/relation/similarity_validation.hpp"

#include <cmath>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr {
namespace {

void check_matrix(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.rows() != rows || m.cols() != cols)
    throw Error(std::string("similarity: ") + name + " is " + std::to_string(m.rows()) + "x" +
                std::to_string(m.cols()) + ", expected " + std::to_string(rows) + "x" +
                std::to_string(cols));
  if (!m.allFinite()) throw Error(std::string("similarity: ") + name + " has non-finite entries");
}

}  // namespace

std::string similarity_text(double value) {
  std::ostringstream out;
  out.precision(6);
  out << value;
  return out.str();
}

void validate_similarity_system(const SimilarityInput& system) {
  const Eigen::Index n = system.A.rows();
  if (n < 1) throw Error("similarity: A is empty");
  check_matrix(system.A, n, n, "A");
  if (system.Bw.cols() < 1) throw Error("similarity: Bw has no columns (no noise)");
  check_matrix(system.Bw, n, system.Bw.cols(), "Bw");
  check_matrix(system.C, system.C.rows(), n, "C");
  if (system.cell_widths.size() != n)
    throw Error("similarity: " + std::to_string(system.cell_widths.size()) +
                " cell widths for a state of dimension " + std::to_string(n));
  for (Eigen::Index d = 0; d < n; ++d)
    if (!std::isfinite(system.cell_widths(d)) || system.cell_widths(d) < 0.0)
      throw Error("similarity: cell width " + std::to_string(d + 1) + " is " +
                  similarity_text(system.cell_widths(d)) + ", expected a finite value >= 0");
  if (system.lambda_grid < 1)
    throw Error("similarity: lambda_grid is " + std::to_string(system.lambda_grid) + ", expected >= 1");
}

void validate_weighting_matrix(const SimilarityInput& system, const Eigen::MatrixXd& D) {
  check_matrix(D, system.A.rows(), system.A.rows(), "D");
  const WeightingDefect defect = weighting_matrix_defect(D, system.C);
  if (defect == WeightingDefect::none) return;
  if (defect != WeightingDefect::violates_output_condition)
    throw Error(std::string("similarity: D ") + weighting_defect_text(defect));
  const double ratio = output_condition_ratio(system.C, D);
  throw Error("similarity: D violates C'C <= D (condition 1 of the relation): the largest "
              "eigenvalue of (C'C, D) is " + similarity_text(ratio) +
              ", expected <= 1; scale D up by at least that factor");
}

void validate_epsilon(double epsilon) {
  if (!(epsilon > 0.0) || !std::isfinite(epsilon))
    throw Error("similarity: epsilon must be finite and > 0, got " + similarity_text(epsilon));
}

void validate_similarity_input(const SimilarityInput& input) {
  validate_similarity_system(input);
  if (input.epsilon.empty()) throw Error("similarity: no layers (epsilon is empty)");
  for (std::size_t i = 0; i < input.epsilon.size(); ++i) {
    if (!std::isfinite(input.epsilon[i]) || input.epsilon[i] <= 0.0)
      throw Error("similarity: epsilon of layer " + std::to_string(i + 1) + " is " +
                  similarity_text(input.epsilon[i]) + ", expected a finite value > 0");
    if (i > 0 && !(input.epsilon[i] < input.epsilon[i - 1]))
      throw Error("similarity: epsilon must be strictly decreasing over layers, but layer " +
                  std::to_string(i + 1) + " has " + similarity_text(input.epsilon[i]) + " after " +
                  similarity_text(input.epsilon[i - 1]));
  }
  if (input.D) validate_weighting_matrix(input, *input.D);
}

}  // namespace mlsr
