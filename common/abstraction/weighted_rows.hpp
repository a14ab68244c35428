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

inline constexpr std::int64_t weighted_rows_tile = 128;

// The tile length for rows of `inner` entries in `outer` independent blocks: at most
// weighted_rows_tile, and small enough that there are ≥ 16 tiles to share among threads.
inline std::int64_t weighted_rows_tile_for(std::int64_t inner, std::int64_t outer) {
  if (inner <= 64) return inner;
  const std::int64_t wanted_tiles = std::max<std::int64_t>(1, (16 + outer - 1) / outer);
  std::int64_t tile = (inner + wanted_tiles - 1) / wanted_tiles;
  tile = std::clamp<std::int64_t>((tile + 7) / 8 * 8, std::min<std::int64_t>(64, weighted_rows_tile), weighted_rows_tile);
  return std::min(tile, inner);
}

template <int K>
inline void weighted_rows_fixed(const double* weights, int count, const double* src, double* dst) {
  // Four independent partial sums (t mod 4) hide the latency of the multiply-add chain;
  // they are combined in a fixed order, so the result does not depend on threads.
  double s0[K] = {}, s1[K] = {}, s2[K] = {}, s3[K] = {};
  int t = 0;
  for (; t + 4 <= count; t += 4) {
    const double* r = src + t * K;
    for (int k = 0; k < K; ++k) {
      s0[k] += weights[t] * r[k];
      s1[k] += weights[t + 1] * r[K + k];
      s2[k] += weights[t + 2] * r[2 * K + k];
      s3[k] += weights[t + 3] * r[3 * K + k];
    }
  }
  for (; t < count; ++t)
    for (int k = 0; k < K; ++k) s0[k] += weights[t] * src[t * K + k];
  for (int k = 0; k < K; ++k) dst[k] = (s0[k] + s1[k]) + (s2[k] + s3[k]);
}

// Out of line: on x86-64 it is compiled three times (baseline, x86-64-v3 = AVX2 + FMA,
// x86-64-v4 = AVX-512 + FMA) and the loader picks the clone the CPU supports. FMA rounds once instead of
// twice, so the rounding slack of the callers still bounds the error; results may
// differ in the last bits between CPUs (never between thread counts).
void weighted_rows(const double* weights, int count, const double* src, std::int64_t stride, std::int64_t length,
                   double* dst);

}  // namespace mlsr
