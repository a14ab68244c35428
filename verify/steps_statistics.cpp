#include "verify/steps_statistics.hpp"

#include <algorithm>
#include <limits>

namespace mlsr {

StepsToAccept steps_to_accept(std::vector<std::int32_t>& counts) {
  StepsToAccept s;
  s.count = static_cast<std::int64_t>(counts.size());
  if (counts.empty()) {
    s.mean = std::numeric_limits<double>::quiet_NaN();
    s.quantiles.fill(-1);
    return s;
  }
  std::sort(counts.begin(), counts.end());
  std::int64_t sum = 0;  // exact: at most 2e9 runs × horizon, in 64 bits
  for (std::int32_t c : counts) sum += c;
  s.mean = static_cast<double>(sum) / static_cast<double>(s.count);
  for (int k = 0; k < steps_quantile_count; ++k) {
    // Nearest rank: the ⌈k·n/100⌉-th smallest (1-based), the smallest for k = 0.
    const std::int64_t rank = std::max<std::int64_t>(1, (k * s.count + 99) / 100);
    s.quantiles[static_cast<size_t>(k)] = counts[static_cast<size_t>(rank - 1)];
  }
  return s;
}

}  // namespace mlsr
