#include "synth/pipeline/dp_memory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstdint>

#include "common/core/error.hpp"
#include "common/core/thread_count.hpp"
#include "common/core/memory.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/model/slab_partition.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"

namespace mlsr {

DpMemory dp_memory(const DpMemoryInput& in) {
  DpMemory m;
  const double LA = static_cast<double>(in.layers) * std::max(in.active_states, 0);
  const double slots = static_cast<double>(in.cells) * LA;
  m.slots = static_cast<std::int64_t>(std::min(slots, 4e18));
  constexpr double d = sizeof(double), i32 = sizeof(std::int32_t);
  const bool exact = in.method == AbstractionMethod::exact;
  const bool separable = in.method == AbstractionMethod::separable;
  const bool block = in.method == AbstractionMethod::block;

  // Workspace (synth/dp/dp_workspace.hpp, DpRun::allocate): V, V_next, W, difference, previous_difference;
  // choice_input/layer and previous_input/layer; present; the running maximum `best`
  // (exact Jacobi, separable); the saved certified state (saved_V/input/layer) whenever a
  // step or the interval check may have to restore it; cell_any per cell; W_read.
  double per_slot = 5 * d + 4 * i32 + 1;
  if ((exact && !in.gauss_seidel) || separable || block) per_slot += d;
  if (in.extrapolate || in.upper_bound || in.policy_steps) per_slot += d + 2 * i32;
  m.workspace = slots * per_slot + static_cast<double>(in.cells) + static_cast<double>(in.read_cells) * LA * d;

  // FastBuffers: expectation and scratch, workspace_cells × L·A each.
  if (!exact)
    m.fast_buffers = 2.0 * static_cast<double>(std::max(in.workspace_cells, separable || block ? in.cells : 0)) * LA * d;
  if (block) m.stage_cache = static_cast<double>(in.block_work_bytes);
  if (separable && in.stage_groups > 0)
    m.stage_cache = (in.stage_groups + 1.0) * static_cast<double>(in.stage_cells) * LA * d;

  // Policy steps: selector (int64) and frozen per slot whenever enabled; at the first step
  // the candidate and the GMRES basis (restart + 1 vectors and one work vector, gmres.hpp);
  // the per-row partial sums of the dot products (≤ restart per row).
  if (in.policy_steps)
    m.policy_steps = slots * (sizeof(std::int64_t) + 1 + d + (in.policy_restart + 2.0) * d) +
                     static_cast<double>(in.axis0_rows) * (in.policy_restart + 1.0) * d;

  // The result (layers × all DFA states × cells): value, input, next_layer; a distributed
  // run's rank 0 also gathers the whole grid's arrays.
  const double result_slots = static_cast<double>(in.cells + in.gathered_cells) * in.layers * in.dfa_states;
  m.result = result_slots * (d + 2 * i32);
  // The interval check: its margin (later U′ by workspace slot) and the result's upper values.
  if (in.upper_bound) m.upper_bound = slots * d + result_slots * d;
  constexpr double mib = 1 << 20;
  m.allowance = mib * (1 + std::max(in.threads, 1));
  // Held during the DP (synthesize_layers allocates them before it): per layer the labels'
  // offsets (cells × DFA states + 1 int64), all successor states (int32), the output points
  // of the labels (a local of synthesize_layers alive until the DP returns) and the layer
  // structure's cell_present (+ fixed_next) bytes and state_present.
  // And the heap the construction's per-cell lists can leave resident (see the header).
  m.labels_heap = static_cast<double>(in.cells) * static_cast<double>(in.label_heap_per_cell);
  m.labels = in.layers * ((static_cast<double>(in.cells) * in.dfa_states + 1.0) * sizeof(std::int64_t)) +
             static_cast<double>(in.successor_states) * i32 + static_cast<double>(in.cells) * in.output_dim * d +
             in.layers * (static_cast<double>(in.structure_cells) * (in.fixed_switching ? 2.0 : 1.0) + in.dfa_states) +
             m.labels_heap;
  m.abstraction = static_cast<double>(in.abstraction_bytes);
  if (in.progress) {
    const double words = std::ceil(std::max(in.inputs, 1) * static_cast<double>(in.layers) / 64.0);
    const double nominal = (static_cast<double>(in.cells) * in.dfa_states + 1.0) * sizeof(std::int64_t) +
                           static_cast<double>(in.cells) * in.dfa_states * i32 +
                           static_cast<double>(in.cells) * in.output_dim * d;
    const double choice = result_slots * (2 * i32 + 2 * d);
    const double steps = slots * (1 + 7 * d + 8 * words + 2 * i32) + m.fast_buffers + nominal + choice;
    const double dp_peak = m.total();
    const double steps_peak = m.result + m.upper_bound + m.allowance + m.labels + m.abstraction + m.stage_cache + steps;
    const double evaluation_extra = m.result + nominal + choice + result_slots * d;
    m.progress = std::max(steps_peak - dp_peak, evaluation_extra);
  }
  return m;
}

namespace {

// R: the empty letter and every set of regions whose closed boxes meet (depth first, adding
// a region only while the intersection stays nonempty).
std::vector<std::uint32_t> meeting_letters(const std::vector<Region>& regions) {
  std::vector<std::uint32_t> letters{0U};
  auto visit = [&](auto&& self, std::size_t next, std::uint32_t letter, const Box& meet) -> void {
    for (std::size_t k = next; k < regions.size(); ++k) {
      const Box narrower{meet.lower.cwiseMax(regions[k].box.lower), meet.upper.cwiseMin(regions[k].box.upper)};
      if ((narrower.lower.array() > narrower.upper.array()).any()) continue;
      const std::uint32_t with = letter | (1U << k);
      letters.push_back(with);
      self(self, k + 1, with, narrower);
    }
  };
  for (std::size_t k = 0; k < regions.size(); ++k) {
    letters.push_back(1U << k);
    visit(visit, k + 1, 1U << k, regions[k].box);
  }
  return letters;
}

std::int64_t successor_bound(const Dfa& dfa, const std::vector<std::uint32_t>& letters) {
  std::int64_t bound = 0;
  std::vector<int> seen(static_cast<std::size_t>(std::max(dfa.num_states, 0)), -1);
  for (int q = 0; q < dfa.num_states; ++q)
    for (const std::uint32_t letter : letters) {
      int& mark = seen[static_cast<std::size_t>(dfa.next(q, letter))];
      if (mark != q) {
        mark = q;
        ++bound;
      }
    }
  return bound;
}

}  // namespace

std::int64_t successor_bound(const Dfa& dfa, const std::vector<Region>& regions) {
  return successor_bound(dfa, meeting_letters(regions));
}

std::int64_t label_heap_per_cell(const Dfa& dfa, const std::vector<Region>& regions) {
  // One layer's temporaries of epsilon_successors, per cell: the list's header, the count of
  // every DFA state, and the list's chunk — it holds at most B successors plus the |R|
  // letters' states of the state being added before its duplicates go, push_back doubles
  // its capacity, glibc's chunk is the request + 8 rounded up to 16 and at least 32 — plus
  // 32 bytes for the holes the per-cell temporaries of letters_in_ball leave between lists.
  const std::vector<std::uint32_t> letters = meeting_letters(regions);
  const std::int64_t most = successor_bound(dfa, letters) + static_cast<std::int64_t>(letters.size());
  std::int64_t capacity = 1;
  while (capacity < most) capacity *= 2;
  const std::int64_t chunk = std::max<std::int64_t>(32, (capacity * 4 + 8 + 15) / 16 * 16);
  return static_cast<std::int64_t>(sizeof(std::vector<std::int32_t>)) +
         static_cast<std::int64_t>(sizeof(std::int32_t)) * std::max(dfa.num_states, 0) + chunk + 32;
}

int dp_layer_count(const Problem& problem) {
  if (!problem.layers_auto) return problem.num_layers();
  return problem.layers_auto->most_layers();
}

std::string describe_dp_memory(const DpMemory& m, bool with_policy_steps) {
  auto bytes = [](double b) { return format_bytes(static_cast<std::int64_t>(std::min(b, 4e18))); };
  std::string text = bytes(with_policy_steps ? m.total() : m.without_policy_steps()) + " (";
  bool first = true;
  auto part = [&](const char* name, double b) {
    if (b <= 0.0) return;
    text += (first ? "" : ", ") + std::string(name) + " " + bytes(b);
    first = false;
  };
  part("workspace", m.workspace);
  part("expectation buffers", m.fast_buffers);
  part("stage cache", m.stage_cache);
  if (with_policy_steps) part("policy steps (GMRES)", m.policy_steps);
  part("interval check", m.upper_bound);
  part("result", m.result);
  part("threads and small buffers", m.allowance);
  part("ε-labels and layer structure", m.labels);
  part("the abstraction, held alongside", m.abstraction);
  part("progress optimisation", m.progress);
  return text + ")";
}

DpMemoryInput dp_memory_bound(const DpMemorySetup& setup, int layers, const SynthesisOptions& options) {
  const Problem& gp = setup.grid_problem;
  const Grid& grid = setup.grid;
  DpMemoryInput in;
  in.method = setup.method;
  in.cells = setup.slab ? setup.slab->size() : grid.num_cells;
  in.layers = layers;
  in.active_states = std::max(setup.dfa.num_active(), 0);
  in.dfa_states = setup.dfa.num_states;
  const std::int64_t row_cells = std::max<std::int64_t>(slab_row_cells(grid.cells), 1);
  in.axis0_rows = in.cells / row_cells;
  in.gauss_seidel = gp.gauss_seidel && in.method == AbstractionMethod::exact;
  in.extrapolate = options.extrapolate;
  in.upper_bound = options.upper_bound || options.interval_check;
  RobustDpSettings settings;
  settings.policy_steps = options.policy_steps;
  settings.tolerance = gp.synthesis_tolerance;
  in.policy_steps = policy_steps_can_run(setup.dfa, settings);  // the GMRES basis only where steps can run
  in.policy_restart = RobustDpSettings{}.policy_restart;
  in.threads = thread_count(options.threads);
  in.read_cells = setup.slab ? in.cells : 0;
  switch (in.method) {
    case AbstractionMethod::separable:
      in.workspace_cells = in.cells;
      in.stage_groups = grid.dim() > 1 ? separable_stage_groups(setup.model, setup.inputs) : 0;  // 1-D: no shared stages
      in.stage_cells = in.cells;
      break;
    case AbstractionMethod::snapped: {
      // estimate_snapped_bytes counts the convolution as 2 extended arrays of K doubles.
      const auto M = static_cast<std::int64_t>(setup.inputs.rows());
      const double per_vector =
          static_cast<double>(estimate_snapped_bytes(grid, setup.model, M, gp.truncation_tolerance, 1, setup.slab)) -
          static_cast<double>(estimate_snapped_bytes(grid, setup.model, M, gp.truncation_tolerance, 0, setup.slab));
      in.workspace_cells = static_cast<std::int64_t>(std::ceil(per_vector / (2.0 * sizeof(double))));
      break;
    }
    case AbstractionMethod::block: {
      in.workspace_cells = in.cells;
      const int LA = std::max(1, layers * in.active_states);
      const BlockEstimate e = estimate_block_abstraction(setup.model, grid, setup.inputs, gp.truncation_tolerance, LA);
      in.block_work_bytes = e.work_bytes(in.cells);  // a slab: its own cells (the read rows come after the build)
      break;
    }
    default:
      break;
  }
  // Rank 0 of a distributed run gathers the whole grid's value and policy arrays.
  if (setup.slab && setup.gathers) in.gathered_cells = grid.num_cells;
  in.successor_states = static_cast<std::int64_t>(layers) * in.cells * successor_bound(setup.dfa, gp.regions);
  in.label_heap_per_cell = label_heap_per_cell(setup.dfa, gp.regions);
  in.output_dim = static_cast<int>(setup.model.C.rows());
  in.structure_cells = grid.num_cells + (setup.slab ? setup.slab->size() : 0);
  in.fixed_switching = gp.switching_mode == SwitchingMode::fixed;
  in.progress = gp.progress_slack > 0.0 && !setup.slab && options.upper_bound;  // as solve_layers_dp
  in.inputs = static_cast<int>(setup.inputs.rows());
  return in;
}

DpMemoryInput dp_memory_input(const Synthesis& s, int layers, const SynthesisOptions& options, bool built) {
  const bool gathers = options.communicator && options.communicator->rank() == 0;
  DpMemoryInput in = dp_memory_bound({s.grid_problem, s.model, s.grid, s.dfa, s.inputs, s.choice.method, s.slab, gathers},
                                     layers, options);
  if (built) {
    const std::int64_t row_cells = std::max<std::int64_t>(slab_row_cells(s.grid.cells), 1);
    std::visit(Overloaded{[&](const SeparableAbstraction& a) {
                            in.workspace_cells = a.workspace_cells;
                            in.stage_groups = a.share_stages ? a.num_stage_groups : 0;
                            in.stage_cells = a.read_rows * row_cells;
                            if (s.slab) in.read_cells = a.read_rows * row_cells;
                            in.abstraction_bytes = a.bytes();
                          },
                          [&](const BlockAbstraction& a) {
                            in.block_work_bytes = a.work_bytes(std::max(1, layers * in.active_states));
                            if (s.slab) in.read_cells = a.read_cells;
                            in.abstraction_bytes = a.bytes();
                          },
                          [&](const SnappedAbstraction& a) {
                            in.workspace_cells = a.workspace_cells;
                            if (s.slab) in.read_cells = a.read_cells;
                            in.abstraction_bytes = a.bytes();
                          },
                          [&](const Abstraction& a) {
                            if (s.slab) in.read_cells = a.read_cells;
                            in.abstraction_bytes = a.bytes();
                          }},
               s.abstraction);
  }
  // The labels of these layers, once synthesize_layers has built them: their own sizes.
  bool labelled = static_cast<int>(s.successors.size()) == layers && s.layers.num_layers == layers;
  for (const EpsilonSuccessors& e : s.successors) labelled = labelled && e.num_cells() == in.cells;
  if (labelled) {
    in.successor_states = 0;
    for (const EpsilonSuccessors& e : s.successors) in.successor_states += static_cast<std::int64_t>(e.states.capacity());
  }
  return in;
}

std::string memory_limit_option(double bytes) {
  // --memory-limit takes GiB; rounded up so that the figure given is accepted.
  char text[64];
  double gib = bytes / static_cast<double>(std::int64_t{1} << 30);
  std::snprintf(text, sizeof text, "%.3g", gib);
  for (int k = 0; k < 8 && std::strtod(text, nullptr) < gib; ++k) std::snprintf(text, sizeof text, "%.3g", gib *= 1.001);
  return std::string("--memory-limit ") + text;
}

std::string dp_memory_refusal(const std::string& source, const DpMemoryInput& in, std::int64_t limit, bool distributed) {
  const DpMemory m = dp_memory(in);
  const double needed = m.without_policy_steps();
  if (needed <= static_cast<double>(limit)) return {};
  return source + (m.abstraction > 0.0 ? ": the dynamic program and the abstraction it reads need about "
                                        : ": the dynamic program needs about ") +
         describe_dp_memory(m, false) +
         (in.policy_steps ? " without its optional policy steps" : "") + " for " + std::to_string(in.cells) +
         (distributed ? " cells of this process" : " cells") + " × " + std::to_string(in.layers) + " layers × " +
         std::to_string(in.active_states) + " active DFA states, above the memory limit of " + format_bytes(limit) +
         (distributed ? " per process" : "") +
         "; what would be accepted: fewer cells (state_space.cells), fewer layers, more processes (mpirun) or " +
         memory_limit_option(needed) + (distributed ? " (per process)" : "");
}

void check_dp_memory(const Synthesis& s, const DpMemoryInput& in, std::int64_t limit) {
  const std::string refusal = dp_memory_refusal(s.grid_problem.source_path, in, limit, s.slab.has_value());
  if (!refusal.empty()) throw Error(refusal);
}

}  // namespace mlsr
