#include "common/abstraction/weighted_rows.hpp"

namespace mlsr {

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void weighted_rows(const double* weights, int count, const double* src, std::int64_t stride, std::int64_t length,
                   double* dst) {
  if (stride == length) switch (length) {
      case 1: weighted_rows_fixed<1>(weights, count, src, dst); return;
      case 2: weighted_rows_fixed<2>(weights, count, src, dst); return;
      case 3: weighted_rows_fixed<3>(weights, count, src, dst); return;
      case 4: weighted_rows_fixed<4>(weights, count, src, dst); return;
      case 8: weighted_rows_fixed<8>(weights, count, src, dst); return;
      default: break;
    }
  // Blocks of 32 entries summed in registers over all rows (no store per row).
  constexpr std::int64_t block = 32;
  std::int64_t i0 = 0;
  for (; i0 + block <= length; i0 += block) {
    double acc[block] = {};
    for (int t = 0; t < count; ++t) {
      const double w = weights[t];
      const double* row = src + t * stride + i0;
      for (std::int64_t k = 0; k < block; ++k) acc[k] += w * row[k];
    }
    for (std::int64_t k = 0; k < block; ++k) dst[i0 + k] = acc[k];
  }
  if (i0 == length) return;
  std::fill(dst + i0, dst + length, 0.0);
  for (int t = 0; t < count; ++t) {
    const double w = weights[t];
    const double* row = src + t * stride;
    for (std::int64_t i = i0; i < length; ++i) dst[i] += w * row[i];
  }
}

}  // namespace mlsr
