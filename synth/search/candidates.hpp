// The candidate layer sets of the layer search (layer_search.hpp): what a candidate is, how
// the ε to try are ordered, and the problem layers a candidate stands for.
//
// Pure functions of their arguments (no quantification, no DP): spread and add_order only
// reorder the feasible ε of the curve, insert_layer keeps ε decreasing, candidate_key names a
// candidate exactly (17 digits) so that an evaluation is never run twice.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/spec/box.hpp"
#include "common/spec/problem.hpp"

namespace mlsr::layer_search {

struct Candidate {
  std::vector<double> epsilon;            // decreasing
  std::vector<std::optional<Box>> cover;  // per layer
};

// The items reordered so that every prefix spreads over the list (first, last, middle, …).
std::vector<double> spread(const std::vector<double>& items);
// The feasible ε to try as a further layer next to the `present` ones, nearest first.
std::vector<double> add_order(const std::vector<double>& feasible, const std::vector<double>& present);
// c with a layer at `epsilon` (all of X) inserted where ε stays decreasing.
Candidate insert_layer(const Candidate& c, double epsilon);
// The problem's [[layers]] of a candidate (ε and cover).
std::vector<LayerSpec> specs(const Candidate& c);
// The candidate's identity for the evaluation cache, apart for ranking (fewer sweeps) DPs.
std::string candidate_key(const Candidate& c, bool ranking);

}  // namespace mlsr::layer_search
