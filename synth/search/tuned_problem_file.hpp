// The tuned problem file of `mlsr tune -o` and mlsr.tune(output=...): the layer search's winner
// as a plain problem (explicit [[layers]], covers, similarity.D or a box's w,
// abstraction.method), written atomically so that `mlsr synth` on it reproduces the bound
// without the search. The text is read back and checked first: a formatting slip would
// silently change the bound it reproduces (an internal Error).
#pragma once

#include <string>

#include "synth/search/layer_search.hpp"

namespace mlsr {

void write_tuned_problem(const std::string& path, const LayerSearchResult& result);

}  // namespace mlsr
