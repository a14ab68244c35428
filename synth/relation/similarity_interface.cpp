#include "synth/relation/similarity_interface.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>
#include <sstream>

#include "common/core/error.hpp"
#include "synth/lmi/invariant_ellipsoid.hpp"
#include "synth/lmi/margin_ladder.hpp"
#include "synth/relation/similarity_box.hpp"
#include "synth/relation/similarity_check.hpp"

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

// feedback = "optimised" with the ellipsoid: one K and D from the smallest invariant ellipsoid of
// e⁺ = (A + B K) e − β (layer 1's self-pair with F = 0) whose excursion is within the margin
// (invariant_ellipsoid.hpp, X = ε² D⁻¹, Y = K X); the pairs are then quantified as with that K given.
SimilarityInput optimised_ellipsoid_gain(const SimilarityInput& input, std::vector<std::string>& notes) {
  if (input.D)
    throw Error("similarity: [interface] feedback = \"optimised\" with the ellipsoid computes D together with K; "
                "expected no [similarity] D, or feedback = \"given\" with K");
  const Eigen::MatrixXd raw = deviation_vertices(input.cell_widths);
  const double scale = std::max(raw.colwise().norm().maxCoeff(), 1e-300);
  InvariantEllipsoidProblem sdp;
  sdp.A = input.A;
  sdp.B = input.B;
  sdp.C = input.C;
  sdp.vertices = raw / scale;
  sdp.excursion = input.margin * (1.0 - 1e-6) / scale;  // a little inside the margin: the check adds rounding
  int solves = 0;
  const std::vector<EllipsoidCandidate> candidates = invariant_ellipsoid_search(sdp, margin_ladder[0], solves);
  const double eps = input.epsilon.front();
  for (std::size_t c = 0; c < candidates.size() && c < 5 && candidates[c].has_point; ++c) {
    const Eigen::MatrixXd X = candidates[c].X * (scale * scale);
    const Eigen::LLT<Eigen::MatrixXd> llt(X);
    if (llt.info() != Eigen::Success) continue;
    const Eigen::MatrixXd K = llt.solve((candidates[c].Y * (scale * scale)).transpose()).transpose();
    const Eigen::MatrixXd X_inverse = llt.solve(Eigen::MatrixXd::Identity(X.rows(), X.cols()));
    Eigen::MatrixXd D = 0.5 * (X_inverse + X_inverse.transpose()) * (eps * eps);  // R_1 = the ellipsoid
    // ε_1 below the smallest radius: R_1 inside it (δ > 0)
    const bool repaired = repair_output_condition(D, input.C) != 1.0;
    const ErrorSet set = ErrorSet::ellipsoid(D);
    bool within_margin = K.allFinite();
    for (Eigen::Index a = 0; a < K.rows() && within_margin; ++a)
      within_margin = input_excursion(set, eps, K.row(a)) * (1.0 + 1e-12) <= input.margin(a);
    if (!within_margin) continue;
    std::ostringstream s;
    s << "interface.feedback = \"optimised\" (ellipsoid): K = [" << K << "], the smallest output radius of an "
      << "invariant ellipsoid with |K e| ≤ margin is " << std::sqrt(std::max(0.0, candidates[c].objective)) * scale
      << " (layer 1's epsilon = " << eps << (repaired ? ", below it: δ > 0" : "") << "; " << solves << " SDPs)";
    notes.push_back(s.str());
    SimilarityInput given = input;
    given.feedback = FeedbackMode::given;
    given.K = K;
    given.D = D;
    return given;
  }
  throw Error("similarity: [interface] feedback = \"optimised\": no ellipsoid with a gain K inside interface.margin "
              "is invariant under the grid deviation (" + std::to_string(solves) + " SDPs); what would work: a larger "
              "interface.margin, a finer grid, feedback = \"given\" with K, or [similarity] shape = \"box\"");
}

}  // namespace

LayerSimilarity quantify_with_interface(const SimilarityInput& input) {
  validate_interface(input);
  const std::size_t L = input.epsilon.size();
  if (input.feedback == FeedbackMode::optimised && input.shape == RelationShape::box) return quantify_box_layers(input);
  if (input.feedback == FeedbackMode::optimised) {
    std::vector<std::string> notes;
    LayerSimilarity result = quantify_with_interface(optimised_ellipsoid_gain(input, notes));
    result.warnings.insert(result.warnings.begin(), notes.begin(), notes.end());
    return result;
  }
  SimilarityInput closed = input;
  closed.A = input.A + input.B * input.K;
  closed.feedback = FeedbackMode::none;
  LayerSimilarity result = quantify_layers(closed);
  const ErrorSet& set = result.set;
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
