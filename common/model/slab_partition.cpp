#include "common/model/slab_partition.hpp"

#include <string>

#include "common/core/error.hpp"

namespace mlsr {

std::int64_t slab_row_cells(const std::vector<int>& cells) {
  std::int64_t row = 1;
  for (size_t d = 1; d < cells.size(); ++d) row *= cells[d];
  return row;
}

bool is_whole_rows(const CellRange& range, const std::vector<int>& cells) {
  std::int64_t total = 1;
  for (int c : cells) total *= c;
  const std::int64_t row = slab_row_cells(cells);
  return range.first >= 0 && range.first <= range.end && range.end <= total && range.first % row == 0 &&
         range.end % row == 0;
}

CellRange slab_of(const std::vector<int>& cells, int rank, int ranks) {
  ensure(!cells.empty() && ranks >= 1 && rank >= 0 && rank < ranks, "slab_of: rank within [0, ranks)");
  const std::int64_t rows = cells[0];
  if (rows < ranks)
    throw Error("the grid has " + std::to_string(rows) + " cells along its first axis, fewer than the " +
                std::to_string(ranks) + " processes (each needs one slab of at least one row); use fewer processes");
  const std::int64_t row = slab_row_cells(cells);
  return {rows * rank / ranks * row, rows * (rank + 1) / ranks * row};
}

}  // namespace mlsr
