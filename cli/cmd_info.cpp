// `mlsr info PROBLEM [--memory-limit GIB] [--build] [--json]`: the sizes of a problem
// before any heavy work — dimensions, cells, inputs, DFA states, the abstraction method
// the synthesis would use (auto resolved, with its reason and work per DP sweep),
// transitions, the memory each abstraction needs and the dynamic program's memory (the
// bound the synthesis checks before it builds anything, synth/dp_memory.hpp).
#include <algorithm>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/error.hpp"
#include "common/abstraction.hpp"
#include "common/block_abstraction.hpp"
#include "common/abstraction_choice.hpp"
#include "common/separable_abstraction.hpp"
#include "common/snapped_abstraction.hpp"
#include "synth/dp_memory.hpp"
#include "synth/synthesis.hpp"
#include "common/grid.hpp"
#include "common/memory.hpp"
#include "common/slab_partition.hpp"
#include "cli/mpi_session.hpp"
#include "common/model.hpp"
#include "common/problem.hpp"

namespace mlsr::cli {
namespace {

// The grid layers' relation (SPEC §15) and interface, e.g. "ellipsoid (D computed from layer 1), u = û".
std::string relation_line(const Problem& p) {
  std::string s = relation_shape_name(p.similarity_shape);
  if (p.similarity_shape == RelationShape::box)
    s += p.similarity_box ? " (w given)" : " (w computed: smallest invariant box of layer 1's self-pair)";
  else
    s += p.D ? " (D given)" : " (D computed from layer 1)";
  switch (p.interface.feedback) {
    case FeedbackMode::none: s += ", interface u = û"; break;
    case FeedbackMode::given: s += ", interface u = û + K (x − x̂), K given"; break;
    case FeedbackMode::optimised: s += ", interface u = û + K_ij (x − x̂), K_ij optimised per pair"; break;
  }
  if (p.interface.feedback != FeedbackMode::none) {
    std::ostringstream margin;
    margin << p.interface.margin.transpose();
    s += " (margin " + margin.str() + ")";
  }
  if (p.reduction) s += "; R_r: ellipsoid";
  return s;
}

// "2", or for [layers_auto] "automatic: count 2 (objective initial_state, budget 300 s)".
std::string layers_line(const Problem& p) {
  if (!p.layers_auto) return std::to_string(p.num_layers());
  const LayersAuto& a = *p.layers_auto;
  std::ostringstream s;
  s << "automatic: count "
    << (a.count == 0 ? "auto (up to " + std::to_string(LayersAuto::max_auto_layers) + ")" : std::to_string(a.count))
    << " (objective " << (a.objective == LayerObjective::mean ? "mean" : "initial_state") << ", budget "
    << a.budget_seconds << " s; `mlsr tune` chooses them)";
  return s.str();
}

}  // namespace

void add_info_command(CLI::App& app, int& exit_code) {
  struct Options {
    std::string problem;
    bool json = false;
    bool build = false;
    double memory_limit_gib = 0;
  };
  auto options = std::make_shared<Options>();
  auto* sub = app.add_subcommand("info", "Sizes of a problem: cells, inputs, transitions, memory");
  sub->add_option("PROBLEM", options->problem, "problem file (TOML)")->required();
  sub->add_flag("--json", options->json, "print one JSON object on stdout");
  sub->add_flag("--build", options->build, "also build the exact abstraction and report its exact size");
  sub->add_option("--memory-limit", options->memory_limit_gib, "memory limit in GiB (default: 80 % of RAM)")
      ->check(CLI::PositiveNumber);
  sub->callback([options, &exit_code] {
    const Problem loaded = load_problem(options->problem);
    // With a [reduction] the grid is that of the reduced model x_r (SPEC §12).
    Problem problem;
    LinearModel model;
    Grid grid;
    try {  // a model or grid that cannot be abstracted is reported with the file it came from
      problem = loaded.reduction ? reduced_setup(loaded).grid_problem : loaded;
      model = grid_linear_model(problem, loaded.reduction.has_value());
      grid = make_grid(problem, model);
    } catch (const Error& e) {
      throw Error(loaded.source_path + ": " + e.what(), e.kind());
    }
    const Eigen::MatrixXd inputs = make_input_points(problem.input_space, problem.input_points);
    // Under mpirun the bounds are per process: those of the largest slab (docs/distributed.md).
    Communicator* comm = communicator();
    const int processes = comm ? comm->size() : 1;
    std::optional<CellRange> largest;
    AbstractionSize size = estimate_abstraction_size(grid, model, inputs.rows(), problem.truncation_tolerance);
    if (comm) {
      size.bytes_bound = -1;
      for (int r = 0; r < processes; ++r) {
        const CellRange slab = slab_of(grid.cells, r, processes);
        const AbstractionSize here =
            estimate_abstraction_size(grid, model, inputs.rows(), problem.truncation_tolerance, slab);
        if (here.bytes_bound > size.bytes_bound) {
          size = here;
          largest = slab;
        }
      }
      size.inside_cells = std::count(grid.inside.begin(), grid.inside.end(), 1);
    }
    const std::int64_t limit = options->memory_limit_gib > 0
                                   ? static_cast<std::int64_t>(options->memory_limit_gib * (1 << 30))
                                   : default_memory_limit_bytes();
    const Dfa dfa = problem_dfa(problem);
    // [layers_auto]: the method and the DP are sized for the largest layer count the search
    // tries, as the layer search sizes its abstraction.
    const int dp_layers = dp_layer_count(problem);
    Problem sized = problem;
    if (problem.layers_auto) sized.layers.assign(static_cast<size_t>(dp_layers), LayerSpec{});
    const AbstractionChoice choice = problem_abstraction_choice(sized, model, grid, dfa, limit * processes);
    const int active = dfa.num_active();
    const int K = dp_layers * active;
    const std::int64_t separable_bytes =
        is_separable(model) ? estimate_separable_bytes(grid, model, inputs.rows(), problem.truncation_tolerance) : -1;
    const std::int64_t snapped_bytes =
        estimate_snapped_bytes(grid, model, inputs.rows(), problem.truncation_tolerance, K, largest);
    // The block mode: its rows' bound (the work arrays are the DP's, in dp_memory); -1: n/a.
    std::int64_t block_bytes = -1;
    if (choice.block_applies) {
      block_bytes = 0;
      for (const AbstractionSize& z : estimate_block_abstraction(model, grid, inputs, problem.truncation_tolerance, K).sizes)
        block_bytes += z.bytes_bound;
    }

    nlohmann::json j;
    j["name"] = problem.name;
    j["state_dim"] = problem.state_dim();
    j["input_dim"] = problem.input_dim();
    j["output_dim"] = problem.output_dim();
    j["noise_dim"] = problem.noise_dim();
    j["rotated_grid"] = model.rotated;
    j["num_cells"] = grid.num_cells;
    j["num_inside_cells"] = size.inside_cells;
    j["num_inputs"] = inputs.rows();
    // [layers_auto]: the search decides (null), or its fixed count.
    j["num_layers"] = !problem.layers_auto           ? nlohmann::json(problem.num_layers())
                      : problem.layers_auto->count > 0 ? nlohmann::json(problem.layers_auto->count)
                                                      : nlohmann::json(nullptr);
    j["relation"] = relation_line(problem);
    if (problem.layers_auto)
      j["layers_auto"] = {{"count", problem.layers_auto->count == 0 ? nlohmann::json("auto") : nlohmann::json(problem.layers_auto->count)},
                          {"objective", problem.layers_auto->objective == LayerObjective::mean ? "mean" : "initial_state"},
                          {"budget_seconds", problem.layers_auto->budget_seconds}};
    j["num_dfa_states"] = dfa.num_states;
    j["abstraction_method"] = abstraction_method_name(choice.method);
    j["abstraction_choice"] = choice.reason;
    // The sweep the DP runs: Gauss–Seidel only in the exact mode (synth warns when it is asked for elsewhere).
    const bool gauss_seidel = problem.gauss_seidel && choice.method == AbstractionMethod::exact;
    j["sweep"] = gauss_seidel ? "gauss-seidel" : "jacobi";
    j["separable_threshold"] = separable_threshold_name(choice.separable);  // behind work_per_sweep.separable
    j["work_per_sweep"] = {{"exact", choice.exact_work}, {"separable", choice.separable_work},
                           {"snapped", choice.snapped_work}, {"block", choice.block_work}};
    j["seconds_per_sweep"] = {{"exact", choice.exact_seconds}, {"separable", choice.separable_seconds},
                              {"snapped", choice.snapped_seconds}, {"block", choice.block_seconds}};
    j["blocks"] = choice.blocks;               // the coordinates' blocks of A and the noise
    j["block_bytes_bound"] = block_bytes;      // -1: not block-diagonal with a block of ≥ 2 coordinates
    j["expected_sweeps"] = choice.expected_sweeps;
    j["separable_bytes_bound"] = separable_bytes;  // -1: A is not diagonal
    j["snapped_bytes_bound"] = snapped_bytes;
    j["atoms"] = problem.atom_names();
    j["formula"] = problem.formula;
    j["nonzeros_bound"] = size.nonzeros_bound;
    j["memory_bytes_bound"] = size.bytes_bound;
    j["memory_limit_bytes"] = limit;
    j["processes"] = processes;  // > 1: the bounds and the limit are per process
    j["fits_in_memory"] = size.bytes_bound <= limit;
    // Does any form of the abstraction fit? If none does, say what would.
    std::int64_t smallest = std::min(size.bytes_bound, snapped_bytes);
    if (separable_bytes >= 0) smallest = std::min(smallest, separable_bytes);
    if (block_bytes >= 0) smallest = std::min(smallest, block_bytes);
    j["any_abstraction_fits"] = smallest <= limit;
    const std::string no_fit =
        "no form of the abstraction fits in the memory limit (smallest " + format_bytes(smallest) + " for " +
        std::to_string(grid.num_cells) + " cells in " + std::to_string(problem.state_dim()) +
        " dimensions); what would work: a coarser grid (state_space.cells), fewer inputs (inputs.points), a larger "
        "abstraction.tolerance, a [reduction] section (SPEC §12) that grids fewer dimensions, or a higher --memory-limit";
    if (smallest > limit) j["does_not_fit"] = no_fit;

    // The DP's memory as the synthesis checks it before the build (the same DpMemoryInput);
    // under mpirun that of the process that needs most (rank 0 also gathers the result).
    const SynthesisOptions synthesis_options;
    DpMemoryInput dp_input;
    DpMemory dp;
    for (int r = 0; r < processes; ++r) {
      const std::optional<CellRange> slab =
          comm ? std::optional<CellRange>(slab_of(grid.cells, r, processes)) : std::nullopt;
      const DpMemoryInput here =
          dp_memory_bound({sized, model, grid, dfa, inputs, choice.method, slab, comm && r == 0}, dp_layers,
                          synthesis_options);
      const DpMemory m = dp_memory(here);
      if (r == 0 || m.without_policy_steps() > dp.without_policy_steps()) {
        dp_input = here;
        dp = m;
      }
    }
    const std::string dp_refusal = dp_memory_refusal(problem.source_path, dp_input, limit, comm != nullptr);
    const bool dp_fits = dp_refusal.empty();
    const bool dp_fits_with_steps = dp.total() <= static_cast<double>(limit);
    // After the build the synthesis checks the DP together with the abstraction it reads
    // (held during the DP): here a bound of the chosen method's tables.
    const std::int64_t held_bound =
        choice.method == AbstractionMethod::separable ? separable_bytes
        : choice.method == AbstractionMethod::snapped
            ? estimate_snapped_bytes(grid, model, inputs.rows(), problem.truncation_tolerance, 0, largest)
        : choice.method == AbstractionMethod::block ? block_bytes
                                                    : size.bytes_bound;
    const double together = dp.without_policy_steps() + static_cast<double>(held_bound);
    const bool together_fits = together <= static_cast<double>(limit);
    {
      auto whole = [](double b) { return static_cast<std::int64_t>(std::min(b, 4e18)); };
      nlohmann::json d;
      d["method"] = abstraction_method_name(choice.method);
      d["layers"] = dp_layers;
      if (problem.layers_auto) d["layers_note"] = "the largest layer count the layer search tries";
      d["cells"] = dp_input.cells;  // under mpirun: of the process that needs most
      d["active_dfa_states"] = dp_input.active_states;
      d["bytes"] = whole(dp.total());
      d["bytes_without_policy_steps"] = whole(dp.without_policy_steps());
      d["policy_steps_counted"] = dp_input.policy_steps;
      d["components"] = {{"workspace", whole(dp.workspace)},       {"expectation_buffers", whole(dp.fast_buffers)},
                         {"stage_cache", whole(dp.stage_cache)},   {"policy_steps", whole(dp.policy_steps)},
                         {"interval_check", whole(dp.upper_bound)}, {"result", whole(dp.result)},
                         {"allowance", whole(dp.allowance)},       {"labels", whole(dp.labels)}};
      d["labels_bytes"] = whole(dp.labels);
      d["summary"] = describe_dp_memory(dp, false);
      d["memory_limit_bytes"] = limit;
      d["fits"] = dp_fits;                         // synth refuses the problem otherwise
      d["fits_with_policy_steps"] = dp_fits_with_steps;  // else synth runs without them
      if (!dp_fits) d["does_not_fit"] = dp_refusal;
      d["abstraction_bytes_bound"] = held_bound;  // the chosen method's tables, at most
      d["bytes_with_abstraction_bound"] = whole(together);
      d["fits_with_abstraction"] = together_fits;  // false: synth may refuse after the build (it checks the built sizes)
      j["dp_memory"] = d;
    }
    if (!is_root()) {
      exit_code = 0;
      return;
    }
    if (options->build) {
      const Abstraction abs = build_abstraction(model, grid, inputs, problem.truncation_tolerance, limit);
      j["nonzeros"] = abs.nonzeros();
      j["max_truncated_mass"] = abs.max_truncated_mass();
    }
    if (options->json) {
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << "problem      " << problem.name << " (" << options->problem << ")\n"
                << "dimensions   n = " << problem.state_dim() << ", m = " << problem.input_dim()
                << ", q = " << problem.output_dim() << ", p = " << problem.noise_dim()
                << (model.rotated ? " (grid in the noise eigenframe)" : "") << "\n"
                << "cells        " << grid.num_cells;
      if (size.inside_cells != grid.num_cells) std::cout << " (" << size.inside_cells << " inside X)";
      std::cout << "\ninputs       " << inputs.rows() << "\n"
                << "layers       " << layers_line(problem) << "\n"
                << "relation     " << relation_line(problem) << "\n"
                << "formula      " << problem.formula << " (" << dfa.num_states << " DFA states, " << active
                << " active)\n"
                << "abstraction  " << abstraction_method_name(choice.method) << " — " << choice.reason << "\n"
                << "sweep        " << (gauss_seidel ? "gauss-seidel" : "jacobi")
                << (problem.gauss_seidel && !gauss_seidel
                        ? std::string(" (sweep = \"gauss-seidel\" applies to the exact abstraction only; the ") +
                              abstraction_method_name(choice.method) + " mode runs Jacobi sweeps)"
                        : std::string())
                << "\n"
                << "transitions  ≤ " << size.nonzeros_bound;
      if (options->build) std::cout << " (built: " << j["nonzeros"].get<std::int64_t>() << ")";
      std::cout << "\nmemory       ≤ " << format_bytes(size.bytes_bound) << " for the exact abstraction (limit "
                << format_bytes(limit) << (size.bytes_bound <= limit ? ")" : ", does NOT fit)")
                << (processes > 1 ? " per process of " + std::to_string(processes) : std::string()) << "\n";
      if (separable_bytes >= 0) std::cout << "             ≤ " << format_bytes(separable_bytes) << " separable\n";
      std::cout << "             ≤ " << format_bytes(snapped_bytes) << " snapped (tables and one sweep's workspace)\n";
      if (block_bytes >= 0) std::cout << "             ≤ " << format_bytes(block_bytes) << " block (rows of every block)\n";
      if (!choice.blocks.empty()) {
        char work[160];
        std::snprintf(work, sizeof work, "%.3g multiply-adds, ~%.3g s per sweep", choice.block_work, choice.block_seconds);
        std::cout << "blocks       " << choice.blocks << ": "
                  << (choice.block_applies ? std::string("block mode ") + work + (choice.block_fits ? "" : ", does NOT fit")
                                           : std::string("block mode n/a (one block, or every block 1-D: exact or separable)"))
                  << "\n";
        char separable_text[32] = "n/a";
        if (choice.separable_work > 0) std::snprintf(separable_text, sizeof separable_text, "%.3g s", choice.separable_seconds);
        std::snprintf(work, sizeof work, "exact %.3g s, separable %s, snapped %.3g s per sweep; %lld sweeps expected",
                      choice.exact_seconds, separable_text, choice.snapped_seconds,
                      static_cast<long long>(choice.expected_sweeps));
        std::cout << "modes        " << work << "\n";
      }
      std::cout << "DP memory    ≈ " << format_bytes(static_cast<std::int64_t>(dp.without_policy_steps()))
                << (dp_input.policy_steps ? ", " + format_bytes(static_cast<std::int64_t>(dp.total())) +
                                                " with policy steps"
                                          : std::string())
                << " (" << abstraction_method_name(choice.method) << ", " << dp_input.cells << " cells × "
                << dp_layers << " layers × " << dp_input.active_states << " active states"
                << (problem.layers_auto ? ", the most layers the layer search tries" : "")
                << (processes > 1 ? ", per process" : "") << "; of which ε-labels and layer structure "
                << format_bytes(static_cast<std::int64_t>(dp.labels)) << "): "
                << (!dp_fits              ? "does NOT fit"
                    : dp_fits_with_steps ? "fits"
                                         : "fits without its optional policy steps only (synth turns them off)")
                << "\n"
                << "together     ≤ " << format_bytes(static_cast<std::int64_t>(together)) << " with the "
                << abstraction_method_name(choice.method) << " abstraction's tables (≤ " << format_bytes(held_bound)
                << "), held during the DP: "
                << (together_fits ? "fits" : "may NOT fit (synth checks the built sizes after the build)") << "\n";
      if (smallest > limit) std::cout << "verdict      " << no_fit << "\n";
      if (!dp_fits) std::cout << "verdict      " << dp_refusal << "\n";
    }
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
