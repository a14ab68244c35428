// delta_from_r and quantify_layers: the layers of SPEC §5, one entry that hands each relation
// to its file. See similarity.hpp and docs/similarity.md. One pair with D fixed is
// ellipsoid_pair.cpp's, D from layer 1's self-pair weighting_matrix.cpp's, the box
// similarity_box.cpp's, the interface similarity_interface.cpp's; every shape's L×L table is
// assembled by layer_table.cpp.
#include "synth/relation/similarity.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "synth/relation/similarity_box.hpp"
#include "synth/relation/similarity_interface.hpp"
#include "synth/relation/similarity_validation.hpp"

namespace mlsr {

double delta_from_r(double r) {
  if (!(r >= 0.0)) return 1.0;
  // Identical Gaussians: the distance is exactly 0 (erf(0) = 0 exactly), not 4 ulps of
  // the smallest subnormal, which printed as δ = 2e-323 for every δ = 0 relation.
  if (r == 0.0) return 0.0;
  const double exact = std::erf(r / (2.0 * std::numbers::sqrt2));
  // A few ulps up: erf is accurate to about one ulp.
  double up = exact;
  for (int k = 0; k < 4; ++k) up = std::nextafter(up, 2.0);
  return std::min(1.0, up);
}

LayerSimilarity quantify_layers(const SimilarityInput& input) {
  if (input.feedback != FeedbackMode::none) return quantify_with_interface(input);
  if (input.shape == RelationShape::box) return quantify_box_layers(input);
  validate_similarity_input(input);
  const Eigen::MatrixXd D = input.D ? *input.D : compute_weighting_matrix(input, input.epsilon.front());
  return assemble_layers(input, ErrorSet::ellipsoid(D),
                         [&](double from, double to) { return quantify_pair(input, D, from, to); });
}

}  // namespace mlsr
