// One stage of the block mode's contraction (common/abstraction/block_abstraction.hpp,
// docs/abstraction-modes.md "block"). Source and target are laid out as lines × S × inner
// (S: the states of the block's sub-grid, the rows of P):
//
//   target[(o·S + s)·inner + i] = Σ_{e ∈ row s of P} p_e · source[(o·S + col_e)·inner + i]
//
// for o < lines, s < S, i < inner; each entry is one multiply-add chain over the row's entries
// in ascending column order, so the bits do not depend on the thread count.
//
// Zero source values are skipped, and that changes no bit: p_e ≥ 0 and the values are ≥ 0,
// so a skipped term is p·(±0) = ±0, and a chain that starts at +0 is never −0, so adding the
// term would give back the same acc. Per job (a line o, and a tile of the inner axis when
// inner > 8) the stage finds the first and the last source state with a non-zero value in the
// job's lanes and runs each row over its entries in that column range only (the columns are
// ascending: two binary searches); a job without one writes zeros. With 3–8 lanes a job is a
// pair of lines (o, o + 1) that share each entry's loads and run over the union of their two
// ranges (the extra terms are zeros: no bit changes), a line without non-zeros being written
// as zeros and the other run alone. Why it pays: a DP's values
// are 0 wherever every DFA successor is the sink (outside the safe set of a G, …), which on
// bas4d is 84 % of the cells — 60 % of the first stage's lines and about half of each row.
//
// The hot loops allocate nothing. Returns the multiply-adds done (kept terms × lanes), a sum
// of per-job counts: the same for any thread count, like the values.
//
// A slab (docs/distributed.md) runs a stage on part of the grid (BlockStageShape): per line
// the target holds the rows [row_first, row_end) of P only and the source the states
// [source_first, source_first + source_states) only, which must hold every column of those
// rows:
//
//   target[(o·(row_end − row_first) + s − row_first)·inner + i]
//       = Σ_{e ∈ row s of P} p_e · source[(o·source_states + col_e − source_first)·inner + i].
//
// Each entry is bitwise that of the stage on the whole source: the same terms in the same
// order, and the zeros the slab's scan does not skip are the ones the whole scan would have
// (a column outside the slab's non-zero range is a zero of the slab's source, or no column
// of its rows).
#pragma once

#include <cstdint>

#include "common/abstraction/abstraction.hpp"

namespace mlsr {

struct BlockStageShape {
  std::int64_t lines = 1, inner = 1;
  std::int64_t row_first = 0, row_end = 0;         // the rows of P the target holds
  std::int64_t source_first = 0, source_states = 0;  // the states the source holds
  // Optional, one flag per job (block_stage_jobs): in, 1 where the job's part of the target
  // already holds +0 (it wrote only zeros there at the last stage of this shape into this
  // target, and nothing else wrote it since: the caller's to know); out, 1 where the job
  // wrote only zeros. Such a job then skips rewriting its zeros (the same bits; bas4d's
  // zero lines were 9 % of its time in memset). nullptr: every job writes its part.
  std::uint8_t* zero_jobs = nullptr;
};

// The jobs of a stage of this shape (the length of BlockStageShape::zero_jobs).
std::int64_t block_stage_jobs(const BlockStageShape& shape);

// The whole stage: every row, every state (S = P's rows).
BlockStageShape whole_block_stage(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner);

// threads: the team when parallel (≤ 0: omp_get_max_threads(), common/core/thread_count.hpp).
std::int64_t block_stage(const TransitionMatrix& P, const BlockStageShape& shape, const double* source, double* target,
                         bool parallel, bool skip_zeros, int threads = 0);

std::int64_t block_stage(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner, const double* source,
                         double* target, bool parallel, int threads = 0);

// The same without skipping zeros (every term of every row): the reference the tests hold
// block_stage to, bit for bit.
std::int64_t block_stage_dense(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner, const double* source,
                               double* target);

}  // namespace mlsr
