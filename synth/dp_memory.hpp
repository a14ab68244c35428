// The memory of one robust DP run (synth/robust_dp.cpp), by component, before it runs,
// and the synthesis's check of it against the memory limit.
//
// Contract: for the sizes given, dp_memory returns at least the bytes that
// robust_dynamic_program allocates and holds at its peak (all of it at once: the peak is
// at the end, when the result arrays are written while the workspace is alive), plus what
// it leaves allocated in the abstraction (the separable stage cache). Vector headers,
// buffers of O(L·A), O(M) or O(axis-0 rows) size, the thread team's stacks and malloc
// arenas and the code first run in the DP are covered by an allowance of 1 MiB + 1 MiB
// per thread (measured: ≈ 0.6 MiB per thread beyond the first). With policy steps on,
// their part is counted whether or not a step is taken (the GMRES basis is allocated at
// the first step). Slots are cells × layers × active DFA states (the DP's value layout);
// the result arrays are layers × all DFA states × cells. Not counted: the ε-labels and
// the layer structure (allocated before the DP) and the abstraction's own tables.
// Test: tests/unit/test_dp_memory.cpp measures the growth of the peak resident set of a
// DP call in every mode, with and without policy steps; the estimate is ≥ it and ≤ 3 × it.
#pragma once

#include <cstdint>
#include <string>

#include "common/problem.hpp"
#include "synth/synthesis.hpp"

namespace mlsr {

struct DpMemoryInput {
  AbstractionMethod method = AbstractionMethod::exact;  // exact, separable or snapped
  std::int64_t cells = 0;      // the DP's cells (a distributed run: this process's slab)
  int layers = 0;
  int active_states = 0;       // active DFA states (the value vectors per layer)
  int dfa_states = 0;          // all DFA states (the result arrays' layout)
  std::int64_t axis0_rows = 0; // axis-0 rows of the cells (the policy steps' row sums)
  // The fast modes' expectation and scratch buffers hold this many rows of L·A values
  // each (separable: max(cells, the slab's read cells); snapped: the convolution
  // workspace, SnappedAbstraction::workspace_cells or a bound of it).
  std::int64_t workspace_cells = 0;
  // Separable with shared stages: the stage cache holds (stage_groups + 1) arrays of
  // stage_cells × L·A values (the groups' partial results and one copy of the values).
  int stage_groups = 0;
  std::int64_t stage_cells = 0;
  std::int64_t read_cells = 0;      // a distributed run: rows of the W array the kernel reads (0: one process)
  std::int64_t gathered_cells = 0;  // a distributed run's rank 0: the whole grid's result arrays it gathers
  bool gauss_seidel = false;        // exact mode: no running-maximum array
  bool extrapolate = true;          // RobustDpSettings of the run
  bool upper_bound = true;
  bool policy_steps = true;
  int policy_restart = 20;
  int threads = 1;  // the DP's OpenMP threads
};

// Bytes by component; total() is their sum.
struct DpMemory {
  std::int64_t slots = 0;         // cells × layers × active states
  double workspace = 0;           // values, successor minima, changes, choices, flags, saved state
  double fast_buffers = 0;        // separable / snapped expectation and scratch
  double stage_cache = 0;         // separable shared stages (kept in the abstraction)
  double policy_steps = 0;        // selectors, frozen flags, the candidate and the GMRES basis
  double upper_bound = 0;         // the interval check's margin / U′ arrays and the result's upper values
  double result = 0;              // the result's value, input and next-layer arrays (and the gathered ones)
  double allowance = 0;           // threads and small buffers (see the contract above)

  double total() const {
    return workspace + fast_buffers + stage_cache + policy_steps + upper_bound + result + allowance;
  }
  double without_policy_steps() const { return total() - policy_steps; }
};

DpMemory dp_memory(const DpMemoryInput& input);

// "1.2 GiB (workspace 800.0 MiB, …)" for messages: the total and every nonzero component.
std::string describe_dp_memory(const DpMemory& memory, bool with_policy_steps = true);

// The sizes of a synthesis's DP with `layers` layers under these options: the built
// abstraction's own figures when `built`, else bounds from the grid and the model (snapped:
// the extended grid of estimate_snapped_bytes, ≥ the convolution workspace; separable and
// distributed: the slab's own cells, which its read rows can exceed — the synthesis checks
// again after the build).
DpMemoryInput dp_memory_input(const Synthesis& s, int layers, const SynthesisOptions& options, bool built);

// "--memory-limit G" with G (GiB, 3 digits) rounded up to at least `bytes`.
std::string memory_limit_option(double bytes);

// Throws Error (bad input) when the DP's arrays without the optional policy steps exceed
// limit_bytes: the message names the cells × layers × active states, the estimate by
// component, the limit and what would be accepted.
void check_dp_memory(const Synthesis& s, const DpMemoryInput& input, std::int64_t limit_bytes);

}  // namespace mlsr
