#include "common/abstraction/block_stage.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>

#include "common/core/thread_count.hpp"

namespace mlsr {

namespace {

// Short inner axes (the last block's stage: inner = the value vectors) are summed in
// registers, one output state at a time; longer ones by tiles of kTile lanes, so that the
// window of source states a row reads stays in cache across neighbouring rows.
constexpr std::int64_t kShortInner = 8;
constexpr std::int64_t kTile = 64;

// `source` holds the states from `first` on (0, or a slab's first read state): column c is
// at source + (c − first)·stride.
template <std::int64_t I>
__attribute__((always_inline)) inline void gather_fixed(const std::int32_t* cols, const double* probs, std::int64_t count,
                                                        const double* source, std::int64_t first, std::int64_t stride,
                                                        double* target) {
  double acc[I] = {};
  for (std::int64_t e = 0; e < count; ++e) {
    const double p = probs[e];
    const double* x = source + (static_cast<std::int64_t>(cols[e]) - first) * stride;
    for (std::int64_t i = 0; i < I; ++i) acc[i] += p * x[i];
  }
  for (std::int64_t i = 0; i < I; ++i) target[i] = acc[i];
}

// One row over `length` ≤ kTile lanes (the last tile of a line may be shorter).
__attribute__((always_inline)) inline void gather_any(const std::int32_t* cols, const double* probs, std::int64_t count,
                                                      const double* source, std::int64_t first, std::int64_t stride,
                                                      std::int64_t length, double* target) {
  double acc[kTile];
  for (std::int64_t i = 0; i < length; ++i) acc[i] = 0.0;
  for (std::int64_t e = 0; e < count; ++e) {
    const double p = probs[e];
    const double* x = source + (static_cast<std::int64_t>(cols[e]) - first) * stride;
    for (std::int64_t i = 0; i < length; ++i) acc[i] += p * x[i];
  }
  std::memcpy(target, acc, static_cast<size_t>(length) * sizeof(double));
}

// [lo, hi): the source states of one job with a non-zero value among its `length` lanes
// (lo = hi = 0: none). src points at lane 0 of state 0; states are `stride` apart.
struct StateRange {
  std::int32_t lo = 0, hi = 0;
};

// On the bits (the sign dropped: −0 counts as 0), so that the scan vectorises.
__attribute__((always_inline)) inline bool any_nonzero(const double* x, std::int64_t length) {
  std::uint64_t bits = 0;
  for (std::int64_t i = 0; i < length; ++i) {
    std::uint64_t b;
    std::memcpy(&b, x + i, sizeof b);
    bits |= b << 1;
  }
  return bits != 0;
}

__attribute__((always_inline)) inline StateRange nonzero_states(const double* src, std::int64_t S, std::int64_t stride, std::int64_t length) {
  std::int64_t lo = 0;
  while (lo < S && !any_nonzero(src + lo * stride, length)) ++lo;
  if (lo == S) return {};
  std::int64_t hi = S;
  while (!any_nonzero(src + (hi - 1) * stride, length)) --hi;
  return {static_cast<std::int32_t>(lo), static_cast<std::int32_t>(hi)};
}

// Every row s of one job (the shape's rows), over its entries with columns in range (all
// with skip_zeros false). I lanes (0: `length`, the short last tile of a line). src points
// at lane 0 of the source's first state (shape.source_first), dst at the first row's.
template <std::int64_t I>
__attribute__((always_inline)) inline std::int64_t rows_over(const TransitionMatrix& P, const BlockStageShape& shape,
                                                             StateRange range, bool skip_zeros, const double* src,
                                                             std::int64_t length, double* dst) {
  const std::int32_t* outer = P.outerIndexPtr();
  const std::int32_t* cols = P.innerIndexPtr();
  const double* probs = P.valuePtr();
  const std::int64_t inner = shape.inner, first_state = shape.source_first;
  std::int64_t done = 0;
  for (std::int64_t s = shape.row_first; s < shape.row_end; ++s) {
    const std::int32_t* first = cols + outer[s];
    const std::int32_t* last = cols + outer[s + 1];
    if (skip_zeros) {
      first = std::lower_bound(first, last, range.lo);
      last = std::lower_bound(first, last, range.hi);
    }
    const std::int64_t begin = first - cols, count = last - first;
    double* out = dst + (s - shape.row_first) * inner;
    if constexpr (I > 0)
      gather_fixed<I>(first, probs + begin, count, src, first_state, inner, out);
    else
      gather_any(first, probs + begin, count, src, first_state, inner, length, out);
    done += count * length;
  }
  return done;
}

// One job: every row of the shape over the lanes [t0, t0 + length) of line o.
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
std::int64_t stage_job(const TransitionMatrix& P, const BlockStageShape& shape, std::int64_t o, std::int64_t t0,
                       std::int64_t length, const double* source, double* target, bool skip_zeros) {
  const std::int64_t inner = shape.inner, rows = shape.row_end - shape.row_first;
  const double* src = source + o * shape.source_states * inner + t0;
  double* dst = target + o * rows * inner + t0;
  // In P's column numbering (the source's states start at shape.source_first).
  const auto first_state = static_cast<std::int32_t>(shape.source_first);
  StateRange range{first_state, static_cast<std::int32_t>(first_state + shape.source_states)};
  if (skip_zeros) {
    range = nonzero_states(src, shape.source_states, inner, length);
    if (range.lo == range.hi) {
      for (std::int64_t s = 0; s < rows; ++s) std::memset(dst + s * inner, 0, static_cast<size_t>(length) * sizeof(double));
      return 0;
    }
    range.lo += first_state;
    range.hi += first_state;
  }
  switch (length) {  // the row loop with the lane count known at compile time
    case 1: return rows_over<1>(P, shape, range, skip_zeros, src, length, dst);
    case 2: return rows_over<2>(P, shape, range, skip_zeros, src, length, dst);
    case 3: return rows_over<3>(P, shape, range, skip_zeros, src, length, dst);
    case 4: return rows_over<4>(P, shape, range, skip_zeros, src, length, dst);
    case 5: return rows_over<5>(P, shape, range, skip_zeros, src, length, dst);
    case 6: return rows_over<6>(P, shape, range, skip_zeros, src, length, dst);
    case 7: return rows_over<7>(P, shape, range, skip_zeros, src, length, dst);
    case 8: return rows_over<8>(P, shape, range, skip_zeros, src, length, dst);
    case kTile: return rows_over<kTile>(P, shape, range, skip_zeros, src, length, dst);
    default: return rows_over<0>(P, shape, range, skip_zeros, src, length, dst);
  }
}

}  // namespace

BlockStageShape whole_block_stage(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner) {
  const std::int64_t S = P.outerSize();
  return {lines, inner, 0, S, 0, S};
}

std::int64_t block_stage(const TransitionMatrix& P, const BlockStageShape& shape, const double* source, double* target,
                         bool parallel, bool skip_zeros, int threads) {
  const std::int64_t inner = shape.inner;
  const std::int64_t tile = inner <= kShortInner ? inner : kTile;
  const std::int64_t tiles = (inner + tile - 1) / tile;
  std::int64_t done = 0;
  // Dynamic: with zeros skipped the jobs' costs differ widely (a zero line costs a scan).
#pragma omp parallel for schedule(dynamic, 4) reduction(+ : done) num_threads(thread_count(threads)) if (parallel)
  for (std::int64_t job = 0; job < shape.lines * tiles; ++job) {
    const std::int64_t o = job / tiles, t0 = (job % tiles) * tile;
    done += stage_job(P, shape, o, t0, std::min(tile, inner - t0), source, target, skip_zeros);
  }
  return done;
}

std::int64_t block_stage(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner, const double* source,
                         double* target, bool parallel, int threads) {
  return block_stage(P, whole_block_stage(P, lines, inner), source, target, parallel, true, threads);
}

std::int64_t block_stage_dense(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner, const double* source,
                               double* target) {
  return block_stage(P, whole_block_stage(P, lines, inner), source, target, false, false);
}

}  // namespace mlsr
