// Figure "tuning": the layer search of synth/search/layer_search.hpp, one bar per
// evaluated configuration (in evaluation order) with its objective (the bound
// the search maximises), the winner highlighted, refused configurations
// (LMI infeasible) at 0 in grey.
//
// Data: tuning.dat: index · objective · bound_at_initial_state · mean_bound ·
//       layers · evaluated (1/0) · ranking (1/0) · winner (1/0) · seconds
#pragma once

#include "plots/figure.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr::plots {

std::vector<DataTable> tuning_chart_data(const LayerSearchResult& search);
std::string tuning_chart_script(const LayerSearchResult& search);
Figure tuning_chart(const LayerSearchResult& search);

}  // namespace mlsr::plots
