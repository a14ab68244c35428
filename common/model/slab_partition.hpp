// The slab decomposition of a grid over processes (docs/distributed.md).
//
// Cells are numbered in C order (common/model/grid.hpp), so axis 0 varies slowest and the
// cells whose axis-0 index lies in [r0, r1) are the contiguous index range
// [r0·stride_0, r1·stride_0). Rank r of R owns the axis-0 rows
// [⌊N_0·r/R⌋, ⌊N_0·(r+1)/R⌋): the slabs are disjoint, ascend with the rank and cover the
// grid; their sizes differ by at most one row. Throws Error when N_0 < R (a rank
// without rows).
#pragma once

#include <cstdint>
#include <vector>

namespace mlsr {

// Cells [first, end) of the grid's C-order numbering.
struct CellRange {
  std::int64_t first = 0, end = 0;
  std::int64_t size() const { return end - first; }
  bool contains(std::int64_t cell) const { return cell >= first && cell < end; }
};

// The slab of `rank` among `ranks` for a grid of `cells` per dimension.
CellRange slab_of(const std::vector<int>& cells, int rank, int ranks);

// The number of cells of one axis-0 row (stride_0).
std::int64_t slab_row_cells(const std::vector<int>& cells);

// Whether `range` is whole axis-0 rows of a grid of `cells` per dimension (possibly none): the
// slabs the abstraction builders accept.
bool is_whole_rows(const CellRange& range, const std::vector<int>& cells);

}  // namespace mlsr
