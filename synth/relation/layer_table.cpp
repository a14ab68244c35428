// assemble_layers: the L×L table of a layer set's pairs, whatever the shape (similarity.hpp).
#include <limits>
#include <string>

#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_validation.hpp"

namespace mlsr {

LayerSimilarity assemble_layers(const SimilarityInput& input, const ErrorSet& set,
                                const std::function<PairSimilarity(double, double)>& pair_of) {
  const std::size_t layers = input.epsilon.size();
  const Eigen::Index L = static_cast<Eigen::Index>(layers);
  LayerSimilarity result;
  result.set = set;
  result.delta = Eigen::MatrixXd::Ones(L, L);
  result.r = Eigen::MatrixXd::Constant(L, L, std::numeric_limits<double>::infinity());
  result.lambda = Eigen::MatrixXd::Zero(L, L);
  result.F.assign(layers, std::vector<Eigen::MatrixXd>(layers));
  for (std::size_t i = 0; i < layers; ++i)
    for (std::size_t j = 0; j < layers; ++j) {
      const PairSimilarity pair = pair_of(input.epsilon[i], input.epsilon[j]);
      const auto ii = static_cast<Eigen::Index>(i), jj = static_cast<Eigen::Index>(j);
      result.F[i][j] = pair.F;
      if (pair.feasible) {
        result.delta(ii, jj) = pair.delta;
        result.r(ii, jj) = pair.r;
        result.lambda(ii, jj) = pair.lambda;
      } else {
        result.warnings.push_back("pair (" + std::to_string(i + 1) + ", " + std::to_string(j + 1) +
                                  ") with epsilon " + similarity_text(input.epsilon[i]) + " -> " +
                                  similarity_text(input.epsilon[j]) +
                                  " is infeasible (" + pair.failure +
                                  "); delta = 1: this switch is never useful");
      }
    }
  return result;
}

}  // namespace mlsr
