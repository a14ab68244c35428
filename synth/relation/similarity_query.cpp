// smallest_epsilon_for_delta and sweep_self_pair. See similarity_query.hpp.
#include "synth/relation/similarity_query.hpp"
#include "synth/relation/similarity_box.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "common/core/error.hpp"

namespace mlsr {

InverseQueryResult smallest_epsilon_for_delta(const SimilarityInput& system,
                                              const Eigen::MatrixXd& D, double epsilon_from,
                                              double target_delta, double relative_tolerance) {
  if (!(target_delta > 0.0 && target_delta < 1.0))
    throw Error("inverse query: target delta is " + std::to_string(target_delta) +
                ", expected a value in (0, 1)");
  if (!(epsilon_from > 0.0) || !std::isfinite(epsilon_from))
    throw Error("inverse query: epsilon_from must be finite and > 0");
  if (!(relative_tolerance > 0.0)) throw Error("inverse query: relative_tolerance must be > 0");
  auto meets = [&](double alpha, PairSimilarity& pair) {
    pair = quantify_pair(system, D, epsilon_from, alpha * epsilon_from);
    return pair.feasible && pair.delta <= target_delta;
  };
  InverseQueryResult result;
  // Bracket: `high` meets the target, `low` does not (or is 0).
  double high = 1.0, low = 0.0;
  PairSimilarity pair;
  while (!meets(high, pair)) {
    low = high;
    high *= 2.0;
    if (high > 1e6)
      throw Error("inverse query: no epsilon_to up to 1e6 x epsilon_from = " +
                  std::to_string(1e6 * epsilon_from) + " reaches delta <= " +
                  std::to_string(target_delta));
  }
  result.pair = pair;
  while (high - low > relative_tolerance * high) {
    const double middle = 0.5 * (low + high);
    ++result.bisection_steps;
    if (meets(middle, pair)) {
      high = middle;
      result.pair = pair;
    } else {
      low = middle;
    }
  }
  result.epsilon_to = high * epsilon_from;
  return result;
}

std::vector<double> sweep_epsilons(double minimum, double maximum, int points) {
  if (!(minimum > 0.0) || !std::isfinite(maximum) || !(maximum >= minimum))
    throw Error("sweep: need 0 < minimum <= maximum, got " + std::to_string(minimum) + " and " +
                std::to_string(maximum));
  if (points < 1) throw Error("sweep: points is " + std::to_string(points) + ", expected >= 1");
  std::vector<double> epsilons;
  for (int k = 0; k < points; ++k)
    epsilons.push_back(points == 1 ? minimum
                                   : minimum + (maximum - minimum) * k / (points - 1));
  return epsilons;
}

std::vector<SweepPoint> sweep_self_pair(const SimilarityInput& system,
                                        const std::vector<double>& epsilons) {
  std::vector<SweepPoint> points;
  for (const double epsilon : epsilons) {
    SimilarityInput single = system;
    single.epsilon = {epsilon};
    validate_similarity_input(single);
    SweepPoint point;
    point.epsilon = epsilon;
    point.r = std::numeric_limits<double>::infinity();
    if (system.feedback != FeedbackMode::none) {  // through the interface (similarity_interface.hpp), as the synthesis
      LayerSimilarity layer;
      try {
        layer = quantify_layers(single);
      } catch (const Error& error) {
        if (error.kind() != ErrorKind::bad_input) throw;
        points.push_back(point);  // no gain within the margin at this ε: infeasible
        continue;
      }
      point.feasible = layer.delta(0, 0) < 1.0;
      if (point.feasible) {
        point.delta = layer.delta(0, 0);
        point.r = layer.r(0, 0);
        point.lambda = layer.lambda(0, 0);
      }
      point.D = layer.set.D;
      points.push_back(point);
      continue;
    }
    if (system.shape == RelationShape::box) {  // the box's own pair (similarity_box.hpp), one w for every ε
      const PairSimilarity pair = quantify_box_pair(single, box_widths(single), epsilon, epsilon);
      point.feasible = pair.feasible;
      if (pair.feasible) {
        point.delta = pair.delta;
        point.r = pair.r;
      }
      points.push_back(point);
      continue;
    }
    try {
      point.D = system.D ? *system.D : compute_weighting_matrix(single, epsilon);
    } catch (const Error& error) {
      if (error.kind() != ErrorKind::bad_input) throw;
      points.push_back(point);  // no D at this ε: infeasible
      continue;
    }
    const PairSimilarity pair = quantify_pair(single, point.D, epsilon, epsilon);
    point.feasible = pair.feasible;
    if (pair.feasible) {
      point.delta = pair.delta;
      point.r = pair.r;
      point.lambda = pair.lambda;
    }
    points.push_back(point);
  }
  return points;
}

}  // namespace mlsr
