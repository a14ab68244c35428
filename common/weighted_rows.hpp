// The inner kernel of the separable and snapped contractions:
//   dst[i] = Σ_{t < count} weights[t] · src[t·inner + i],  i < inner,
// i.e. a weighted sum of `count` consecutive rows of length `inner`. Small row
// lengths (the K value vectors of the last axis) are unrolled at compile time
// and summed in registers; long rows are summed row by row (vectorised).
// Summation order is fixed (t ascending), so results do not depend on threads.
#pragma once

#include <algorithm>
#include <cstdint>

namespace mlsr {

template <int K>
inline void weighted_rows_fixed(const double* weights, int count, const double* src, double* dst) {
  double sum[K] = {};
  for (int t = 0; t < count; ++t) {
    const double w = weights[t];
    for (int k = 0; k < K; ++k) sum[k] += w * src[t * K + k];
  }
  for (int k = 0; k < K; ++k) dst[k] = sum[k];
}

inline void weighted_rows(const double* weights, int count, const double* src, std::int64_t inner, double* dst) {
  switch (inner) {
    case 1: weighted_rows_fixed<1>(weights, count, src, dst); return;
    case 2: weighted_rows_fixed<2>(weights, count, src, dst); return;
    case 3: weighted_rows_fixed<3>(weights, count, src, dst); return;
    case 4: weighted_rows_fixed<4>(weights, count, src, dst); return;
    case 8: weighted_rows_fixed<8>(weights, count, src, dst); return;
    default: break;
  }
  std::fill(dst, dst + inner, 0.0);
  for (int t = 0; t < count; ++t) {
    const double w = weights[t];
    const double* row = src + t * inner;
    for (std::int64_t i = 0; i < inner; ++i) dst[i] += w * row[i];
  }
}

}  // namespace mlsr
