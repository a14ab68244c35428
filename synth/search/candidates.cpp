// The candidate layer sets of the layer search. See candidates.hpp.
#include "synth/search/candidates.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace mlsr::layer_search {
namespace {

// The add stage first tries, next to each present layer, the candidates nearest to these
// ratios ε_new / ε_k (a finer layer close to a coarse one switches at a small δ_12).
constexpr double add_ratios[] = {0.8, 0.6, 1.25, 0.45, 0.9, 0.3};

}  // namespace

// The items reordered so that every prefix spreads over the list: first,
// last, middle, quarters, … (bit-reversed halving).
std::vector<double> spread(const std::vector<double>& items) {
  std::vector<double> out;
  std::vector<char> taken(items.size(), 0);
  auto take = [&](size_t k) {
    if (k < items.size() && !taken[k]) {
      taken[k] = 1;
      out.push_back(items[k]);
    }
  };
  if (items.empty()) return out;
  take(0);
  take(items.size() - 1);
  for (size_t parts = 2; out.size() < items.size(); parts *= 2)
    for (size_t j = 1; j < parts; j += 2) take((items.size() - 1) * j / parts);
  return out;
}

// The candidates for a further layer: first, for each ratio of add_ratios and each present
// layer, the feasible ε nearest to ε_k · ratio (in log distance); then the rest in spread order.
std::vector<double> add_order(const std::vector<double>& feasible, const std::vector<double>& present) {
  std::vector<double> out;
  auto push = [&](double e) {
    if (std::find(out.begin(), out.end(), e) == out.end() &&
        std::find(present.begin(), present.end(), e) == present.end())
      out.push_back(e);
  };
  for (double ratio : add_ratios)
    for (double layer : present) {
      double nearest = 0.0, distance = std::numeric_limits<double>::infinity();
      for (double e : feasible)
        if (std::find(present.begin(), present.end(), e) == present.end() &&
            std::abs(std::log(e / (layer * ratio))) < distance) {
          distance = std::abs(std::log(e / (layer * ratio)));
          nearest = e;
        }
      if (nearest > 0.0) push(nearest);
    }
  for (double e : feasible) push(e);
  return out;
}

Candidate insert_layer(const Candidate& c, double epsilon) {
  Candidate out = c;
  const auto at = std::find_if(out.epsilon.begin(), out.epsilon.end(), [&](double e) { return e < epsilon; });
  const auto k = at - out.epsilon.begin();
  out.epsilon.insert(at, epsilon);
  out.cover.insert(out.cover.begin() + k, std::nullopt);
  return out;
}

std::vector<LayerSpec> specs(const Candidate& c) {
  std::vector<LayerSpec> layers;
  for (size_t i = 0; i < c.epsilon.size(); ++i) {
    LayerSpec l;
    l.epsilon = c.epsilon[i];
    l.cover = c.cover[i];
    layers.push_back(l);
  }
  return layers;
}

std::string candidate_key(const Candidate& c, bool ranking) {
  std::ostringstream k;
  k.precision(17);
  k << ranking;
  for (size_t i = 0; i < c.epsilon.size(); ++i) {
    k << "|" << c.epsilon[i];
    if (c.cover[i]) k << ":" << c.cover[i]->lower.transpose() << ":" << c.cover[i]->upper.transpose();
  }
  return k.str();
}

}  // namespace mlsr::layer_search
