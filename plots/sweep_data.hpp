// The ε–δ trade-off of a single layer (SPEC §5 sweep) as the plots read it:
// rows (ε, δ_self(ε), feasible, r). From sweep_self_pair in memory, or from a
// file written by write_sweep_csv / `mlsr quantify --sweep`:
//   CSV:  a header line naming at least `epsilon` and `delta` (optional
//         `feasible`, `r`, `lambda`), comma-separated, '#' comments allowed;
//   JSON: {"sweep": [{"epsilon": …, "delta": …, …}, …]} or a bare array of such
//         objects, or {"epsilon": [...], "delta": [...]} (parallel arrays).
// Rows are sorted by ε. Throws Error (bad_input) naming the file and what is missing.
#pragma once

#include <string>
#include <vector>

#include "synth/relation/similarity_query.hpp"

namespace mlsr::plots {

struct SweepRow {
  double epsilon = 0.0;
  double delta = 1.0;
  bool feasible = true;
  double r = 0.0;
};

std::vector<SweepRow> sweep_rows(const std::vector<SweepPoint>& points);
std::vector<SweepRow> read_sweep_file(const std::string& path);
void write_sweep_csv(const std::string& path, const std::vector<SweepRow>& rows);

}  // namespace mlsr::plots
