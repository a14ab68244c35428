// The inner kernel of the separable and snapped contractions:
//   dst[i] = Σ_{t < count} weights[t] · src[t·stride + i],  i < length,
// i.e. a weighted sum of `count` rows (`stride` apart) of `length` entries. Small row
// lengths (the K value vectors of the last axis) are unrolled at compile time
// and summed in registers; long rows are summed row by row (vectorised).
// Callers tile long rows (weighted_rows_tile entries) so that the `count`
// input tiles stay in cache across neighbouring outputs.
// Summation order is fixed (t ascending), so results do not depend on threads.
#pragma once

#include <algorithm>
#include <cstdint>

namespace mlsr {

inline constexpr std::int64_t weighted_rows_tile = 512;

template <int K>
inline void weighted_rows_fixed(const double* weights, int count, const double* src, double* dst) {
  double sum[K] = {};
  for (int t = 0; t < count; ++t) {
    const double w = weights[t];
    for (int k = 0; k < K; ++k) sum[k] += w * src[t * K + k];
  }
  for (int k = 0; k < K; ++k) dst[k] = sum[k];
}

inline void weighted_rows(const double* weights, int count, const double* src, std::int64_t stride,
                          std::int64_t length, double* dst) {
  if (stride == length) switch (length) {
    case 1: weighted_rows_fixed<1>(weights, count, src, dst); return;
    case 2: weighted_rows_fixed<2>(weights, count, src, dst); return;
    case 3: weighted_rows_fixed<3>(weights, count, src, dst); return;
    case 4: weighted_rows_fixed<4>(weights, count, src, dst); return;
    case 8: weighted_rows_fixed<8>(weights, count, src, dst); return;
    default: break;
  }
  std::fill(dst, dst + length, 0.0);
  for (int t = 0; t < count; ++t) {
    const double w = weights[t];
    const double* row = src + t * stride;
    for (std::int64_t i = 0; i < length; ++i) dst[i] += w * row[i];
  }
}

}  // namespace mlsr
