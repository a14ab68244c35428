#include "common/abstraction/block_stage.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <type_traits>

#include "common/core/thread_count.hpp"

namespace mlsr {

namespace {

// Short inner axes (the last block's stage: inner = the value vectors) are summed in
// registers (3–8 lanes: four rows and two lines at a time); longer ones by tiles of kTile
// lanes, so that the window of source states a row reads stays in cache across neighbouring
// rows, with the next entries' cache lines prefetched (measured: bench_kernels.cpp,
// docs/benchmarks.md "Kernels").
constexpr std::int64_t kShortInner = 8;
constexpr std::int64_t kTile = 64;
constexpr std::int64_t kAhead = 4;  // entries of prefetch distance in a tile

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
    if constexpr (I >= 16) {
      // A tile's source states lie a whole line's stride apart (another page each): fetch the
      // cache lines of the entry kAhead on while this one is summed (no effect on the bits).
      if (e + kAhead < count) {
        const double* next = source + (static_cast<std::int64_t>(cols[e + kAhead]) - first) * stride;
        for (std::int64_t i = 0; i < I; i += 8) __builtin_prefetch(next + i);
      }
    }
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

// R rows of a short inner axis (3 ≤ I ≤ 8 lanes) at once (register blocking): each row's chain
// runs over its own entries in ascending order, as gather_fixed's, so every entry gets the
// same bits; the R chains are independent, so the multiply-adds overlap instead of waiting on
// one chain's latency. The entries common to all R rows run interleaved, then each row's
// tail. A row is one vector of W = 4 or 8 doubles (GCC vector extensions: zmm in the AVX-512
// clone, ymm pairs in the AVX2 one, SSE in the default). A
// load reads W ≥ I doubles from a state's first lane, the lanes past I belonging to the next
// state: their sums are computed and dropped, lanes 0 … I−1 are the scalar chains' bits (the
// same multiply-adds, contracted to FMA exactly where the scalar code's are, in the same
// order). The caller only passes rows whose loads stay inside the source (row_safe).
using Vec4 = double __attribute__((vector_size(32)));
using Vec8 = double __attribute__((vector_size(64)));

template <std::int64_t I>
constexpr int vector_width() {
  return I <= 4 ? 4 : 8;
}

// N lines at once (N = 2: the same rows of two consecutive lines, `line` doubles apart in
// the source and `line_out` in the target): each entry's column and weight are loaded once
// for both lines' chains.
template <std::int64_t I, int R, int N>
__attribute__((always_inline)) inline void gather_rows_vector(const std::int32_t* const* cols, const double* const* probs,
                                                              const std::int64_t* count, const double* source,
                                                              std::int64_t first, std::int64_t stride,
                                                              std::int64_t line, std::int64_t line_out,
                                                              double* const* target) {
  using V = std::conditional_t<vector_width<I>() == 4, Vec4, Vec8>;
  V acc[N][R];
  for (int n = 0; n < N; ++n)
    for (int r = 0; r < R; ++r) acc[n][r] = V{};
  // Entry e of row r into both lines' chains (the same operations in the same order in both loops).
  const auto add_entry = [&](int r, std::int64_t e) __attribute__((always_inline)) {
    const double p = probs[r][e];
    const double* x = source + (static_cast<std::int64_t>(cols[r][e]) - first) * stride;
    for (int n = 0; n < N; ++n) {
      V xn;
      std::memcpy(&xn, x + n * line, sizeof xn);
      acc[n][r] += p * xn;
    }
  };
  std::int64_t common = count[0];
  for (int r = 1; r < R; ++r) common = std::min(common, count[r]);
  // The rows' common length interleaved (their loads overlap), then each row's remainder.
  for (std::int64_t e = 0; e < common; ++e)
    for (int r = 0; r < R; ++r) add_entry(r, e);
  for (int r = 0; r < R; ++r)
    for (std::int64_t e = common; e < count[r]; ++e) add_entry(r, e);
  for (int n = 0; n < N; ++n)
    for (int r = 0; r < R; ++r)
      std::memcpy(target[r] + n * line_out, &acc[n][r], static_cast<size_t>(I) * sizeof(double));
}

// Rows per register block: 4 independent chains of one vector each. (Blocks of 8 scalar rows
// for 1–2 lanes were tried: GCC vectorised them across the rows without contracting every
// multiply-add the way the one-row loop does, so their bits differed; those stay one row at a
// time.)
constexpr int kBlockRows = 4;

// Whether a vector load at every entry of the row stays inside the source: `readable`
// doubles from src on (the columns ascend, so the last entry decides).
template <std::int64_t I>
__attribute__((always_inline)) inline bool row_safe(const std::int32_t* cols, std::int64_t count, std::int64_t first,
                                                    std::int64_t readable) {
  return count == 0 || (static_cast<std::int64_t>(cols[count - 1]) - first) * I + vector_width<I>() <= readable;
}

// The entries of row s with columns in range (all with skip_zeros false).
struct RowSpan {
  std::int64_t begin = 0, count = 0;
};

__attribute__((always_inline)) inline RowSpan row_span(const TransitionMatrix& P, std::int64_t s, StateRange range,
                                                      bool skip_zeros) {
  const std::int32_t* cols = P.innerIndexPtr();
  const std::int32_t* first = cols + P.outerIndexPtr()[s];
  const std::int32_t* last = cols + P.outerIndexPtr()[s + 1];
  if (skip_zeros) {
    first = std::lower_bound(first, last, range.lo);
    last = std::lower_bound(first, last, range.hi);
  }
  return {first - cols, last - first};
}

// Every row s of one job (the shape's rows), over its entries with columns in range (all
// with skip_zeros false), on N lines (N = 2: lines o and o + 1, 3 ≤ I ≤ kShortInner). I lanes
// (0: `length`, the short last tile of a line). src points at lane 0 of the source's first
// state (shape.source_first) of line o, dst at the first row's; `readable` doubles from src
// on are the source's. Short inner axes (3 ≤ I ≤ kShortInner) go by register blocks of
// kBlockRows rows; the rest (and the rows whose vector loads would leave the source) one
// row and one line at a time.
template <std::int64_t I, int N>
__attribute__((always_inline)) inline std::int64_t rows_over(const TransitionMatrix& P, const BlockStageShape& shape,
                                                             StateRange range, bool skip_zeros, const double* src,
                                                             std::int64_t readable, std::int64_t length, double* dst) {
  const std::int32_t* cols = P.innerIndexPtr();
  const double* probs = P.valuePtr();
  const std::int64_t inner = shape.inner, first_state = shape.source_first;
  const std::int64_t line = shape.source_states * inner, line_out = (shape.row_end - shape.row_first) * inner;
  std::int64_t done = 0;
  std::int64_t s = shape.row_first;
  if constexpr (I >= 3 && I <= kShortInner) {
    constexpr int R = kBlockRows;
    for (; s + R <= shape.row_end; s += R) {
      const std::int32_t* c[R];
      const double* p[R];
      std::int64_t n[R];
      double* out[R];
      bool safe = true;
      for (int r = 0; r < R; ++r) {
        const RowSpan span = row_span(P, s + r, range, skip_zeros);
        c[r] = cols + span.begin;
        p[r] = probs + span.begin;
        n[r] = span.count;
        out[r] = dst + (s + r - shape.row_first) * inner;
        safe = safe && row_safe<I>(c[r], n[r], first_state, readable - (N - 1) * line);
      }
      if (!safe) break;  // the last rows of the source's last line: one by one below
      for (int r = 0; r < R; ++r) done += N * n[r] * I;
      gather_rows_vector<I, R, N>(c, p, n, src, first_state, inner, line, line_out, out);
    }
  }
  for (; s < shape.row_end; ++s) {
    const RowSpan span = row_span(P, s, range, skip_zeros);
    for (int l = 0; l < N; ++l) {
      double* out = dst + l * line_out + (s - shape.row_first) * inner;
      if constexpr (I > 0)
        gather_fixed<I>(cols + span.begin, probs + span.begin, span.count, src + l * line, first_state, inner, out);
      else
        gather_any(cols + span.begin, probs + span.begin, span.count, src + l * line, first_state, inner, length, out);
      done += span.count * length;
    }
  }
  return done;
}

// The row loop with the lane count known at compile time (16 and 32 lanes too: inner 16 ran
// 2.7× faster than through gather_any's run-time length, bench_kernels).
template <int N>
__attribute__((always_inline)) inline std::int64_t rows_by_length(const TransitionMatrix& P, const BlockStageShape& shape,
                                                                  StateRange range, bool skip_zeros, const double* src,
                                                                  std::int64_t readable, std::int64_t length,
                                                                  double* dst) {
  switch (length) {
    case 1: return rows_over<1, 1>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 2: return rows_over<2, 1>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 3: return rows_over<3, N>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 4: return rows_over<4, N>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 5: return rows_over<5, N>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 6: return rows_over<6, N>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 7: return rows_over<7, N>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 8: return rows_over<8, N>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 16: return rows_over<16, 1>(P, shape, range, skip_zeros, src, readable, length, dst);
    case 32: return rows_over<32, 1>(P, shape, range, skip_zeros, src, readable, length, dst);
    case kTile: return rows_over<kTile, 1>(P, shape, range, skip_zeros, src, readable, length, dst);
    default: return rows_over<0, 1>(P, shape, range, skip_zeros, src, readable, length, dst);
  }
}

// Lines that go in pairs (rows_over with N = 2): the vector lanes.
inline bool paired_lanes(std::int64_t inner) { return inner >= 3 && inner <= kShortInner; }

// One job: every row of the shape over the lanes [t0, t0 + length) of `pair` lines from o
// (2: lines o and o + 1, paired_lanes only). A pair runs over the union of the two lines'
// non-zero ranges (a zero term adds +0 to a chain that is ≥ +0: no bit changes), unless one
// of them is all zero, which is then written as zeros and the other runs alone.
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
std::int64_t stage_job(const TransitionMatrix& P, const BlockStageShape& shape, std::int64_t o, int pair,
                       std::int64_t t0, std::int64_t length, const double* source, double* target, bool skip_zeros,
                       std::uint8_t* zero_flag) {
  const std::int64_t inner = shape.inner, rows = shape.row_end - shape.row_first;
  const std::int64_t line = shape.source_states * inner;
  // In P's column numbering (the source's states start at shape.source_first).
  const auto first_state = static_cast<std::int32_t>(shape.source_first);
  StateRange range{first_state, static_cast<std::int32_t>(first_state + shape.source_states)};
  StateRange ranges[2] = {range, range};
  bool live[2] = {true, pair == 2};
  for (int l = 0; l < pair && skip_zeros; ++l) {
    ranges[l] = nonzero_states(source + (o + l) * line + t0, shape.source_states, inner, length);
    live[l] = ranges[l].lo != ranges[l].hi;
    ranges[l].lo += first_state;
    ranges[l].hi += first_state;
  }
  const bool any_live = live[0] || (pair == 2 && live[1]);
  const bool zero_already = zero_flag && *zero_flag;
  if (zero_flag) *zero_flag = !any_live;
  if (!any_live && zero_already) return 0;
  for (int l = 0; l < pair; ++l)
    if (!live[l]) {
      double* dst = target + (o + l) * rows * inner + t0;
      for (std::int64_t s = 0; s < rows; ++s) std::memset(dst + s * inner, 0, static_cast<size_t>(length) * sizeof(double));
    }
  std::int64_t done = 0;
  if (live[0] && live[1]) {
    range = {std::min(ranges[0].lo, ranges[1].lo), std::max(ranges[0].hi, ranges[1].hi)};
    const double* src = source + o * line + t0;
    return rows_by_length<2>(P, shape, range, skip_zeros, src, (shape.lines - o) * line - t0, length,
                             target + o * rows * inner + t0);
  }
  for (int l = 0; l < pair; ++l)
    if (live[l]) {
      const double* src = source + (o + l) * line + t0;
      done += rows_by_length<1>(P, shape, ranges[l], skip_zeros, src, (shape.lines - o - l) * line - t0, length,
                                target + (o + l) * rows * inner + t0);
    }
  return done;
}

}  // namespace

BlockStageShape whole_block_stage(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner) {
  const std::int64_t S = P.outerSize();
  return {lines, inner, 0, S, 0, S};
}

namespace {

// A job: a tile of the inner axis on `per_job` lines (short vector lanes: a pair of lines,
// the last one alone when lines is odd).
struct StageJobs {
  std::int64_t tile = 1, tiles = 1, line_jobs = 1;
  int per_job = 1;
};

StageJobs stage_jobs(const BlockStageShape& shape) {
  StageJobs j;
  j.tile = shape.inner <= kShortInner ? shape.inner : kTile;
  j.tiles = (shape.inner + j.tile - 1) / j.tile;
  j.per_job = paired_lanes(shape.inner) ? 2 : 1;
  j.line_jobs = (shape.lines + j.per_job - 1) / j.per_job;
  return j;
}

}  // namespace

std::int64_t block_stage_jobs(const BlockStageShape& shape) {
  const StageJobs j = stage_jobs(shape);
  return j.line_jobs * j.tiles;
}

std::int64_t block_stage(const TransitionMatrix& P, const BlockStageShape& shape, const double* source, double* target,
                         bool parallel, bool skip_zeros, int threads) {
  const std::int64_t inner = shape.inner;
  const StageJobs jobs = stage_jobs(shape);
  const std::int64_t tile = jobs.tile, tiles = jobs.tiles, line_jobs = jobs.line_jobs;
  const int per_job = jobs.per_job;
  std::int64_t done = 0;
  // Dynamic: with zeros skipped the jobs' costs differ widely (a zero line costs a scan).
#pragma omp parallel for schedule(dynamic, 4) reduction(+ : done) num_threads(thread_count(threads)) if (parallel)
  for (std::int64_t job = 0; job < line_jobs * tiles; ++job) {
    const std::int64_t o = (job / tiles) * per_job, t0 = (job % tiles) * tile;
    const int pair = static_cast<int>(std::min<std::int64_t>(per_job, shape.lines - o));
    done += stage_job(P, shape, o, pair, t0, std::min(tile, inner - t0), source, target, skip_zeros,
                      shape.zero_jobs ? shape.zero_jobs + job : nullptr);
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
