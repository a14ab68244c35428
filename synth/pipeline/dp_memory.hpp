// The memory of one robust DP run (synth/dp/dp_run.hpp), by component, before it runs,
// and the synthesis's check of it against the memory limit.
//
// Contract: for the sizes given, dp_memory returns at least the bytes that
// robust_dynamic_program allocates and holds at its peak (all of it at once: the peak is
// at the end, when the result arrays are written while the workspace is alive), plus what
// it leaves allocated in the abstraction (the separable stage cache), plus what the
// synthesis allocates before the DP and holds during it: the ε-labels of every layer
// (offsets and successor states), their output points and the layer structure (a
// distributed run: the whole grid's and the slab's cut). Vector headers,
// buffers of O(L·A), O(M) or O(axis-0 rows) size, the thread team's stacks and malloc
// arenas and the code first run in the DP are covered by an allowance of 1 MiB + 1 MiB
// per thread (measured: ≈ 0.6 MiB per thread beyond the first). With policy steps on,
// their part is counted whether or not a step is taken (the GMRES basis is allocated at
// the first step). Slots are cells × layers × active DFA states (the DP's value layout);
// the result arrays are layers × all DFA states × cells. Before the labels are built
// their successor lists are bounded by successor_bound (exact offsets, at most that many
// successors per cell); once built, their own sizes count; with them the heap their
// construction can leave resident (label_heap_per_cell, a measured allowance). Once the
// abstraction is built, its tables too (abstraction_bytes: it is held while the DP reads it);
// before, the builder checks them against the limit on its own.
// Test: tests/unit/test_dp_memory.cpp measures the growth of the peak resident set of a
// DP call in every mode, with and without policy steps; the estimate without the labels
// (allocated before the call) is ≥ it and ≤ 3 × it; the labels' bound is ≥ the built
// labels' bytes, which the built estimate counts exactly (plus labels_heap), and the
// labels' component is ≥ the growth of the resident set over their construction.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/logic/dfa.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "common/model/slab_partition.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

struct DpMemoryInput {
  AbstractionMethod method = AbstractionMethod::exact;  // exact, separable, snapped or block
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
  // Block: the work arrays the block kernel keeps (BlockAbstraction::work_bytes for L·A
  // vectors; a slab's are over its read cells).
  std::int64_t block_work_bytes = 0;
  std::int64_t read_cells = 0;      // a distributed run: rows of the W array the kernel reads (0: one process)
  std::int64_t gathered_cells = 0;  // a distributed run's rank 0: the whole grid's result arrays it gathers
  bool gauss_seidel = false;        // exact mode: no running-maximum array
  bool extrapolate = true;          // RobustDpSettings of the run
  bool upper_bound = true;
  bool policy_steps = true;
  int policy_restart = 20;
  int threads = 1;  // the DP's OpenMP threads
  // The ε-labels (one EpsilonSuccessors per layer: cells × DFA states + 1 offsets, one int32
  // per successor state), their output points (cells × output_dim doubles) and the layer
  // structure (a byte per layer and structure cell, two with fixed switching).
  std::int64_t successor_states = 0;  // all layers' successor states (built, or a bound)
  int output_dim = 0;
  std::int64_t structure_cells = 0;   // the whole grid's cells (+ the slab's cut when distributed)
  bool fixed_switching = false;
  std::int64_t label_heap_per_cell = 0;  // label_heap_per_cell of the DFA and regions
  // The built abstraction's tables (Abstraction / SeparableAbstraction / SnappedAbstraction
  // ::bytes()), held during the DP; 0 before the build (the builder checks them on its own).
  std::int64_t abstraction_bytes = 0;
  // The progress optimisation after the DP (synthesis.progress_slack > 0, one process and the
  // final synthesis: synth/pipeline/progress_stage.cpp) and the inputs (its restriction's mask).
  bool progress = false;
  int inputs = 0;
};

// Bytes by component; total() is their sum.
struct DpMemory {
  std::int64_t slots = 0;         // cells × layers × active states
  double workspace = 0;           // values, successor minima, changes, choices, flags, saved state
  double fast_buffers = 0;        // separable / snapped expectation and scratch
  double stage_cache = 0;         // separable shared stages / block work arrays (kept in the abstraction)
  double policy_steps = 0;        // selectors, frozen flags, the candidate and the GMRES basis
  double upper_bound = 0;         // the interval check's margin / U′ arrays and the result's upper values
  double result = 0;              // the result's value, input and next-layer arrays (and the gathered ones)
  double allowance = 0;           // threads and small buffers (see the contract above)
  double labels = 0;              // ε-labels, their output points, the layer structure and labels_heap
  double labels_heap = 0;         // of labels: the heap the labels' construction can leave resident
  double abstraction = 0;         // the built abstraction's tables (DpMemoryInput::abstraction_bytes)
  // What the progress optimisation adds to the DP's peak (0 without it): the larger of its
  // two phases beyond the DP's own peak. Its steps sweeps run after the DP's workspace is
  // freed, with the DP's result, labels and abstraction held: per slot k*, X, the
  // restriction's mask, an expectation array and the steps state (S, next, μ0's value, two
  // changes, the best input and layer), the source's buffers (the fast modes' two, as the
  // DP's), the nominal labels (ε = 0: offsets, one successor per cell and state, the output
  // points) and the choice (two int32 and two doubles per result slot). Its fixed-policy
  // evaluation is a second DP (as large as the first, bounded by it) while the first one's
  // result, the nominal labels, the choice and its start (a double per result slot) are
  // held, and leaves its own result.
  double progress = 0;

  double total() const {
    return workspace + fast_buffers + stage_cache + policy_steps + upper_bound + result + allowance + labels +
           abstraction + progress;
  }
  double without_policy_steps() const { return total() - policy_steps; }
};

DpMemory dp_memory(const DpMemoryInput& input);

// "1.2 GiB (workspace 800.0 MiB, …)" for messages: the total and every nonzero component.
std::string describe_dp_memory(const DpMemory& memory, bool with_policy_steps = true);

// At most this many ε-successor states per cell, over all DFA states, for any radius:
// Σ_q |{τ(q, ℓ) : ℓ ∈ R}| with R the letters some point of ℝ^q has (0, and every set of
// regions whose boxes meet). Sound because letters_in_ball returns only letters of R
// (its exact arrangement: letters of real points; its coarser fallback: sets of boxes whose
// intersection meets the ball's bounding box).
std::int64_t successor_bound(const Dfa& dfa, const std::vector<Region>& regions);

// Bytes per cell that the construction of the labels (epsilon_successors; it used to build
// a list and a count per cell and state, freed at its end) can leave resident during the
// DP: glibc keeps freed chunks below live ones in its heap, and with its default (sliding) mmap threshold a layer's
// large temporaries land there too. Counted once — the next layer's temporaries reuse the
// space — as one layer's temporaries: the list's header, 4 bytes per DFA state, the chunk of
// a list of successor_bound + |R| states grown by doubling, and 32 bytes of holes. Measured
// without malloc_trim (labels' resident growth minus their structures, per cell): default
// allocator 52 (package_delivery_400), 93 (box3d_100) and 71 (the 200 × 200 test problem)
// against 148, 116 and 148 counted; with a fixed 64 KiB mmap threshold 33–55. A measured
// allowance, not a proof. epsilon_successors now writes the offsets and states in place
// (no list per cell); the residue measured then: none, 48 and 12 bytes per cell (kept as is).
std::int64_t label_heap_per_cell(const Dfa& dfa, const std::vector<Region>& regions);

// The largest layer count a synthesis of the problem runs its DP with: its [[layers]], or
// with [layers_auto] the count, or for count "auto" LayersAuto::max_auto_layers (the layer
// search sizes its abstraction and memory check for that many).
int dp_layer_count(const Problem& problem);

// What the DP's sizes depend on before anything is built; prepare_synthesis and `mlsr
// info` form it from the same pieces. grid_problem is the problem of the grid (after a
// [reduction]); inputs its input points; slab this process's cells (distributed) and
// gathers whether it is the rank that gathers the whole grid's result.
struct DpMemorySetup {
  const Problem& grid_problem;
  const LinearModel& model;
  const Grid& grid;
  const Dfa& dfa;
  const Eigen::MatrixXd& inputs;
  AbstractionMethod method = AbstractionMethod::exact;
  std::optional<CellRange> slab;
  bool gathers = false;
};

// Bounds of the DP's sizes with `layers` layers under these options before the abstraction
// and the labels are built (snapped: the extended grid of estimate_snapped_bytes, ≥ the
// convolution workspace; separable and block, distributed: the slab's own cells, which its
// read rows can exceed — the synthesis checks again after the build; labels: successor_bound).
DpMemoryInput dp_memory_bound(const DpMemorySetup& setup, int layers, const SynthesisOptions& options);

// The sizes of a synthesis's DP with `layers` layers: dp_memory_bound of its setup, with
// the built abstraction's own figures when `built`, and the ε-labels' and layer
// structure's own sizes when s holds them for `layers` layers (after synthesize_layers
// built them; before, the bound).
DpMemoryInput dp_memory_input(const Synthesis& s, int layers, const SynthesisOptions& options, bool built);

// "--memory-limit G" with G (GiB, 3 digits) rounded up to at least `bytes`.
std::string memory_limit_option(double bytes);

// The refusal of a DP whose arrays without the optional policy steps exceed limit_bytes
// (empty when they fit): names the cells × layers × active states, the estimate by
// component, the limit and what would be accepted. source: the problem file; distributed:
// the figures are per process.
std::string dp_memory_refusal(const std::string& source, const DpMemoryInput& input, std::int64_t limit_bytes,
                              bool distributed);

// Throws Error (bad input) with dp_memory_refusal's message when it is not empty.
void check_dp_memory(const Synthesis& s, const DpMemoryInput& input, std::int64_t limit_bytes);

}  // namespace mlsr
