#include "synth/similarity_interface.hpp"

#include <limits>
#include <sstream>

#include "common/error.hpp"
#include "synth/similarity_box.hpp"

namespace mlsr {

namespace {

void validate_interface(const SimilarityInput& in) {
  const Eigen::Index n = in.A.rows(), m = in.B.cols();
  if (in.B.rows() != n || m < 1) throw Error("similarity: the interface needs B (n×m) in the grid frame");
  if (in.margin.size() != m || !(in.margin.array() > 0.0).all() || !in.margin.allFinite())
    throw Error("similarity: the interface needs a margin > 0 per input axis (interface.margin)");
  if (in.feedback == FeedbackMode::given && (in.K.rows() != m || in.K.cols() != n || !in.K.allFinite()))
    throw Error("similarity: interface.K must be a finite m×n matrix (" + std::to_string(m) + "×" + std::to_string(n) + ")");
}

}  // namespace

LayerSimilarity quantify_with_interface(const SimilarityInput& input) {
  validate_interface(input);
  const std::size_t L = input.epsilon.size();
  if (input.feedback == FeedbackMode::optimised) {
    if (input.shape != RelationShape::box)
      throw Error("[interface] feedback = \"optimised\" needs [similarity] shape = \"box\" (the ellipsoid's gain "
                  "would make its LMIs bilinear); expected shape = \"box\", or feedback = \"given\" with K");
    return quantify_box_layers(input);
  }
  SimilarityInput closed = input;
  closed.A = input.A + input.B * input.K;
  closed.feedback = FeedbackMode::none;
  LayerSimilarity result = quantify_layers(closed);
  const ErrorSet set = layer_error_set(result);
  result.K.assign(L, std::vector<Eigen::MatrixXd>(L, input.K));
  for (std::size_t i = 0; i < L; ++i)
    for (Eigen::Index a = 0; a < input.K.rows(); ++a) {
      const double excursion = input_excursion(set, input.epsilon[i], input.K.row(a)) * (1.0 + 1e-12);
      if (excursion <= input.margin(a)) continue;
      std::ostringstream s;
      s << "layer " << i + 1 << ": the given K moves input " << a + 1 << " by up to " << excursion
        << " on ε_" << i + 1 << " S, more than interface.margin = " << input.margin(a)
        << "; delta = 1 from this layer (a larger margin or a smaller K would work)";
      result.warnings.push_back(s.str());
      for (std::size_t j = 0; j < L; ++j) {
        const auto ii = static_cast<Eigen::Index>(i), jj = static_cast<Eigen::Index>(j);
        result.delta(ii, jj) = 1.0;
        result.r(ii, jj) = std::numeric_limits<double>::infinity();
        result.lambda(ii, jj) = 0.0;
        result.F[i][j].setZero();
        result.K[i][j].setZero();  // an infeasible pair has no gains (u = û there)
      }
      break;
    }
  return result;
}

}  // namespace mlsr
