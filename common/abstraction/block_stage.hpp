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
// ascending: two binary searches); a job without one writes zeros. Why it pays: a DP's values
// are 0 wherever every DFA successor is the sink (outside the safe set of a G, …), which on
// bas4d is 84 % of the cells — 60 % of the first stage's lines and about half of each row.
//
// The hot loops allocate nothing. Returns the multiply-adds done (kept terms × lanes), a sum
// of per-job counts: the same for any thread count, like the values.
#pragma once

#include <cstdint>

#include "common/abstraction/abstraction.hpp"

namespace mlsr {

std::int64_t block_stage(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner, const double* source,
                         double* target, bool parallel);

// The same without skipping zeros (every term of every row): the reference the tests hold
// block_stage to, bit for bit.
std::int64_t block_stage_dense(const TransitionMatrix& P, std::int64_t lines, std::int64_t inner, const double* source,
                               double* target);

}  // namespace mlsr
