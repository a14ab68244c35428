// `mlsr info PROBLEM [--memory-limit GIB] [--build] [--json]`: the sizes of a problem
// before any heavy work — dimensions, cells, inputs, DFA states, the abstraction method
// the synthesis would use (auto resolved, with its reason and work per DP sweep),
// transitions, the memory each abstraction needs and the dynamic program's memory (the
// bound the synthesis checks before it builds anything, synth/pipeline/dp_memory.hpp).
#include <algorithm>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/core/error.hpp"
#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/abstraction_choice.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "common/model/grid.hpp"
#include "common/core/memory.hpp"
#include "common/model/slab_partition.hpp"
#include "cli/mpi_session.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"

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

// The grid layers' relation and interface, layer by layer (SPEC §15): the layer's ε, the
// shape, its D or box widths (given, or computed), the interface's feedback and margin. One D
// (or box) and one interface serve every grid layer; only ε differs.
nlohmann::json layer_relations_json(const Problem& p) {
  nlohmann::json layers = nlohmann::json::array();
  const char* feedback = p.interface.feedback == FeedbackMode::none        ? "none"
                         : p.interface.feedback == FeedbackMode::optimised ? "optimised"
                                                                           : "given";
  auto values = [](const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  for (size_t i = 0; i < p.layers.size(); ++i) {
    nlohmann::json l;
    l["layer"] = i + 1;
    l["epsilon"] = p.layers[i].epsilon;
    l["shape"] = relation_shape_name(p.similarity_shape);
    if (p.similarity_shape == RelationShape::box)
      l["box_widths"] = p.similarity_box ? nlohmann::json(values(*p.similarity_box)) : nlohmann::json("computed");
    else
      l["D"] = p.D ? "given" : "computed from layer 1";
    l["feedback"] = feedback;
    if (p.interface.feedback != FeedbackMode::none) l["margin"] = values(p.interface.margin);
    layers.push_back(l);
  }
  return layers;
}

// One line a layer: "layer 1      ε = 0.5, ellipsoid (D computed from layer 1), feedback none".
std::string layer_relations_text(const Problem& p) {
  std::ostringstream s;
  for (const nlohmann::json& l : layer_relations_json(p)) {
    const std::string label = "layer " + std::to_string(l["layer"].get<int>());
    s << label << std::string(label.size() < 13 ? 13 - label.size() : 1, ' ') << "ε = " << l["epsilon"].get<double>()
      << ", " << l["shape"].get<std::string>();
    if (l.contains("box_widths"))
      s << " (w " << (l["box_widths"].is_string() ? l["box_widths"].get<std::string>() : "= " + l["box_widths"].dump())
        << ")";
    else
      s << " (D " << l["D"].get<std::string>() << ")";
    s << ", feedback " << l["feedback"].get<std::string>();
    if (l.contains("margin")) s << " (margin " << l["margin"].dump() << ")";
    s << "\n";
  }
  return s.str();
}

struct InfoOptions {
  std::string problem;
  bool json = false;
  bool build = false;
  double memory_limit_gib = 0;
};

// What `mlsr info` reports, computed before anything is printed.
struct InfoFacts {
  Problem problem;  // the grid's problem (with a [reduction], that of x_r)
  LinearModel model;
  Grid grid;
  Eigen::MatrixXd inputs;
  Communicator* comm = nullptr;
  int processes = 1;
  std::optional<CellRange> largest;  // under mpirun: the largest slab
  AbstractionSize size;
  std::int64_t limit = 0;
  Dfa dfa;
  int dp_layers = 0;
  Problem sized;  // the problem with dp_layers layers
  AbstractionChoice choice;
  int active = 0;
  std::int64_t separable_bytes = -1, snapped_bytes = -1, block_bytes = -1;
  bool gauss_seidel = false;  // the sweep the DP runs
  std::int64_t smallest = 0;  // the smallest form of the abstraction
  std::string no_fit;
  DpMemoryInput dp_input;
  DpMemory dp;
  std::string dp_refusal;
  bool dp_fits = false, dp_fits_with_steps = false;
  std::int64_t held_bound = 0;
  double together = 0.0;
  bool together_fits = false;
};

// The grid (with a [reduction] that of x_r, SPEC §12), the inputs and the exact abstraction's
// size; under mpirun the bounds are per process: those of the largest slab (docs/distributed.md).
void abstraction_size_facts(InfoFacts& f, const Problem& loaded, const InfoOptions& options) {
  GridSetup setup = grid_setup(loaded);
  f.problem = std::move(setup.grid_problem);
  f.model = std::move(setup.model);
  f.grid = std::move(setup.grid);
  f.inputs = make_input_points(f.problem.input_space, f.problem.input_points);
  f.comm = communicator();
  f.processes = f.comm ? f.comm->size() : 1;
  const double tolerance = f.problem.truncation_tolerance;
  f.size = estimate_abstraction_size(f.grid, f.model, f.inputs.rows(), tolerance);
  if (f.comm) {
    f.size.bytes_bound = -1;
    for (int r = 0; r < f.processes; ++r) {
      const CellRange slab = slab_of(f.grid.cells, r, f.processes);
      const AbstractionSize here = estimate_abstraction_size(f.grid, f.model, f.inputs.rows(), tolerance, slab);
      if (here.bytes_bound > f.size.bytes_bound) {
        f.size = here;
        f.largest = slab;
      }
    }
    f.size.inside_cells = std::count(f.grid.inside.begin(), f.grid.inside.end(), 1);
  }
  f.limit = options.memory_limit_gib > 0 ? static_cast<std::int64_t>(options.memory_limit_gib * (1 << 30))
                                         : default_memory_limit_bytes();
}

// The method the synthesis would choose, the bounds of every form of the abstraction and
// whether any fits.
void method_facts(InfoFacts& f) {
  const double tolerance = f.problem.truncation_tolerance;
  f.dfa = problem_dfa(f.problem);
  // [layers_auto]: the method and the DP are sized for the largest layer count the search
  // tries, as the layer search sizes its abstraction.
  f.dp_layers = dp_layer_count(f.problem);
  f.sized = f.problem;
  if (f.problem.layers_auto) f.sized.layers.assign(static_cast<size_t>(f.dp_layers), LayerSpec{});
  f.choice = problem_abstraction_choice(f.sized, f.model, f.grid, f.dfa, f.limit * f.processes);
  f.active = f.dfa.num_active();
  const int K = f.dp_layers * f.active;
  f.separable_bytes =
      is_separable(f.model) ? estimate_separable_bytes(f.grid, f.model, f.inputs.rows(), tolerance) : -1;
  f.snapped_bytes = estimate_snapped_bytes(f.grid, f.model, f.inputs.rows(), tolerance, K, f.largest);
  // The block mode: its rows' bound (the work arrays are the DP's, in dp_memory); -1: n/a.
  if (f.choice.block_applies) {
    f.block_bytes = 0;
    for (const AbstractionSize& z : estimate_block_abstraction(f.model, f.grid, f.inputs, tolerance, K).sizes)
      f.block_bytes += z.bytes_bound;
  }
  // Gauss–Seidel only in the exact mode (synth warns when it is asked for elsewhere).
  f.gauss_seidel = f.problem.gauss_seidel && f.choice.method == AbstractionMethod::exact;
  f.smallest = std::min(f.size.bytes_bound, f.snapped_bytes);
  if (f.separable_bytes >= 0) f.smallest = std::min(f.smallest, f.separable_bytes);
  if (f.block_bytes >= 0) f.smallest = std::min(f.smallest, f.block_bytes);
  f.no_fit =
      "no form of the abstraction fits in the memory limit (smallest " + format_bytes(f.smallest) + " for " +
      std::to_string(f.grid.num_cells) + " cells in " + std::to_string(f.problem.state_dim()) +
      " dimensions); what would work: a coarser grid (state_space.cells), fewer inputs (inputs.points), a larger "
      "abstraction.tolerance, a [reduction] section (SPEC §12) that grids fewer dimensions, or a higher --memory-limit";
}

// The DP's memory as the synthesis checks it before the build (the same DpMemoryInput);
// under mpirun that of the process that needs most (rank 0 also gathers the result).
void dp_memory_facts(InfoFacts& f) {
  const SynthesisOptions synthesis_options;
  for (int r = 0; r < f.processes; ++r) {
    const std::optional<CellRange> slab =
        f.comm ? std::optional<CellRange>(slab_of(f.grid.cells, r, f.processes)) : std::nullopt;
    const DpMemoryInput here =
        dp_memory_bound({f.sized, f.model, f.grid, f.dfa, f.inputs, f.choice.method, slab, f.comm && r == 0},
                        f.dp_layers, synthesis_options);
    const DpMemory m = dp_memory(here);
    if (r == 0 || m.without_policy_steps() > f.dp.without_policy_steps()) {
      f.dp_input = here;
      f.dp = m;
    }
  }
  f.dp_refusal = dp_memory_refusal(f.problem.source_path, f.dp_input, f.limit, f.comm != nullptr);
  f.dp_fits = f.dp_refusal.empty();
  f.dp_fits_with_steps = f.dp.total() <= static_cast<double>(f.limit);
  // After the build the synthesis checks the DP together with the abstraction it reads
  // (held during the DP): here a bound of the chosen method's tables.
  f.held_bound = f.choice.method == AbstractionMethod::separable ? f.separable_bytes
                 : f.choice.method == AbstractionMethod::snapped
                     ? estimate_snapped_bytes(f.grid, f.model, f.inputs.rows(), f.problem.truncation_tolerance, 0,
                                              f.largest)
                 : f.choice.method == AbstractionMethod::block ? f.block_bytes
                                                               : f.size.bytes_bound;
  f.together = f.dp.without_policy_steps() + static_cast<double>(f.held_bound);
  f.together_fits = f.together <= static_cast<double>(f.limit);
}

nlohmann::json dp_memory_json(const InfoFacts& f) {
  auto whole = [](double b) { return static_cast<std::int64_t>(std::min(b, 4e18)); };
  const DpMemory& dp = f.dp;
  nlohmann::json d;
  d["method"] = abstraction_method_name(f.choice.method);
  d["layers"] = f.dp_layers;
  if (f.problem.layers_auto) d["layers_note"] = "the largest layer count the layer search tries";
  d["cells"] = f.dp_input.cells;  // under mpirun: of the process that needs most
  d["active_dfa_states"] = f.dp_input.active_states;
  d["bytes"] = whole(dp.total());
  d["bytes_without_policy_steps"] = whole(dp.without_policy_steps());
  d["policy_steps_counted"] = f.dp_input.policy_steps;
  d["components"] = {{"workspace", whole(dp.workspace)},       {"expectation_buffers", whole(dp.fast_buffers)},
                     {"stage_cache", whole(dp.stage_cache)},   {"policy_steps", whole(dp.policy_steps)},
                     {"interval_check", whole(dp.upper_bound)}, {"result", whole(dp.result)},
                     {"allowance", whole(dp.allowance)},       {"labels", whole(dp.labels)}};
  d["labels_bytes"] = whole(dp.labels);
  d["summary"] = describe_dp_memory(dp, false);
  d["memory_limit_bytes"] = f.limit;
  d["fits"] = f.dp_fits;                         // synth refuses the problem otherwise
  d["fits_with_policy_steps"] = f.dp_fits_with_steps;  // else synth runs without them
  if (!f.dp_fits) d["does_not_fit"] = f.dp_refusal;
  d["abstraction_bytes_bound"] = f.held_bound;  // the chosen method's tables, at most
  d["bytes_with_abstraction_bound"] = whole(f.together);
  d["fits_with_abstraction"] = f.together_fits;  // false: synth may refuse after the build (it checks the built sizes)
  return d;
}

nlohmann::json info_json(const InfoFacts& f) {
  const Problem& problem = f.problem;
  const AbstractionChoice& choice = f.choice;
  nlohmann::json j;
  j["name"] = problem.name;
  j["state_dim"] = problem.state_dim();
  j["input_dim"] = problem.input_dim();
  j["output_dim"] = problem.output_dim();
  j["noise_dim"] = problem.noise_dim();
  j["rotated_grid"] = f.model.rotated;
  j["num_cells"] = f.grid.num_cells;
  j["num_inside_cells"] = f.size.inside_cells;
  j["num_inputs"] = f.inputs.rows();
  // [layers_auto]: the search decides (null), or its fixed count.
  j["num_layers"] = !problem.layers_auto           ? nlohmann::json(problem.num_layers())
                    : problem.layers_auto->count > 0 ? nlohmann::json(problem.layers_auto->count)
                                                    : nlohmann::json(nullptr);
  j["relation"] = relation_line(problem);
  j["layer_relations"] = layer_relations_json(problem);
  if (problem.layers_auto)
    j["layers_auto"] = {{"count", problem.layers_auto->count == 0 ? nlohmann::json("auto") : nlohmann::json(problem.layers_auto->count)},
                        {"objective", problem.layers_auto->objective == LayerObjective::mean ? "mean" : "initial_state"},
                        {"budget_seconds", problem.layers_auto->budget_seconds}};
  j["num_dfa_states"] = f.dfa.num_states;
  j["abstraction_method"] = abstraction_method_name(choice.method);
  j["abstraction_choice"] = choice.reason;
  j["sweep"] = f.gauss_seidel ? "gauss-seidel" : "jacobi";
  j["separable_threshold"] = separable_threshold_name(choice.separable);  // behind work_per_sweep.separable
  j["work_per_sweep"] = {{"exact", choice.exact_work}, {"separable", choice.separable_work},
                         {"snapped", choice.snapped_work}, {"block", choice.block_work}};
  j["seconds_per_sweep"] = {{"exact", choice.exact_seconds}, {"separable", choice.separable_seconds},
                            {"snapped", choice.snapped_seconds}, {"block", choice.block_seconds}};
  j["blocks"] = choice.blocks;               // the coordinates' blocks of A and the noise
  j["block_bytes_bound"] = f.block_bytes;    // -1: not block-diagonal with a block of ≥ 2 coordinates
  j["expected_sweeps"] = choice.expected_sweeps;
  j["separable_bytes_bound"] = f.separable_bytes;  // -1: A is not diagonal
  j["snapped_bytes_bound"] = f.snapped_bytes;
  j["atoms"] = problem.atom_names();
  j["formula"] = problem.formula;
  j["nonzeros_bound"] = f.size.nonzeros_bound;
  j["memory_bytes_bound"] = f.size.bytes_bound;
  j["memory_limit_bytes"] = f.limit;
  j["processes"] = f.processes;  // > 1: the bounds and the limit are per process
  j["fits_in_memory"] = f.size.bytes_bound <= f.limit;
  j["any_abstraction_fits"] = f.smallest <= f.limit;
  if (f.smallest > f.limit) j["does_not_fit"] = f.no_fit;
  j["dp_memory"] = dp_memory_json(f);
  return j;
}

// The text lines of the sizes: problem, dimensions, cells, inputs, layers, relation, formula,
// abstraction, sweep, transitions and the abstraction's memory bounds.
void print_size_text(const InfoFacts& f, const nlohmann::json& j, const InfoOptions& options) {
  const Problem& problem = f.problem;
  const AbstractionChoice& choice = f.choice;
  std::cout << "problem      " << problem.name << " (" << options.problem << ")\n"
            << "dimensions   n = " << problem.state_dim() << ", m = " << problem.input_dim()
            << ", q = " << problem.output_dim() << ", p = " << problem.noise_dim()
            << (f.model.rotated ? " (grid in the noise eigenframe)" : "") << "\n"
            << "cells        " << f.grid.num_cells;
  if (f.size.inside_cells != f.grid.num_cells) std::cout << " (" << f.size.inside_cells << " inside X)";
  std::cout << "\ninputs       " << f.inputs.rows() << "\n"
            << "layers       " << layers_line(problem) << "\n"
            << "relation     " << relation_line(problem) << "\n"
            << layer_relations_text(problem)
            << "formula      " << problem.formula << " (" << f.dfa.num_states << " DFA states, " << f.active
            << " active)\n"
            << "abstraction  " << abstraction_method_name(choice.method) << " — " << choice.reason << "\n"
            << "sweep        " << (f.gauss_seidel ? "gauss-seidel" : "jacobi")
            << (problem.gauss_seidel && !f.gauss_seidel
                    ? std::string(" (sweep = \"gauss-seidel\" applies to the exact abstraction only; the ") +
                          abstraction_method_name(choice.method) + " mode runs Jacobi sweeps)"
                    : std::string())
            << "\n"
            << "transitions  ≤ " << f.size.nonzeros_bound;
  if (options.build) std::cout << " (built: " << j["nonzeros"].get<std::int64_t>() << ")";
  std::cout << "\nmemory       ≤ " << format_bytes(f.size.bytes_bound) << " for the exact abstraction (limit "
            << format_bytes(f.limit) << (f.size.bytes_bound <= f.limit ? ")" : ", does NOT fit)")
            << (f.processes > 1 ? " per process of " + std::to_string(f.processes) : std::string()) << "\n";
  if (f.separable_bytes >= 0) std::cout << "             ≤ " << format_bytes(f.separable_bytes) << " separable\n";
  std::cout << "             ≤ " << format_bytes(f.snapped_bytes) << " snapped (tables and one sweep's workspace)\n";
  if (f.block_bytes >= 0) std::cout << "             ≤ " << format_bytes(f.block_bytes) << " block (rows of every block)\n";
}

// The text lines of the modes (blocks, seconds per sweep), the DP's memory and the verdicts.
void print_memory_text(const InfoFacts& f) {
  const Problem& problem = f.problem;
  const AbstractionChoice& choice = f.choice;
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
  std::cout << "DP memory    ≈ " << format_bytes(static_cast<std::int64_t>(f.dp.without_policy_steps()))
            << (f.dp_input.policy_steps ? ", " + format_bytes(static_cast<std::int64_t>(f.dp.total())) +
                                              " with policy steps"
                                        : std::string())
            << " (" << abstraction_method_name(choice.method) << ", " << f.dp_input.cells << " cells × "
            << f.dp_layers << " layers × " << f.dp_input.active_states << " active states"
            << (problem.layers_auto ? ", the most layers the layer search tries" : "")
            << (f.processes > 1 ? ", per process" : "") << "; of which ε-labels and layer structure "
            << format_bytes(static_cast<std::int64_t>(f.dp.labels)) << "): "
            << (!f.dp_fits              ? "does NOT fit"
                : f.dp_fits_with_steps ? "fits"
                                       : "fits without its optional policy steps only (synth turns them off)")
            << "\n"
            << "together     ≤ " << format_bytes(static_cast<std::int64_t>(f.together)) << " with the "
            << abstraction_method_name(choice.method) << " abstraction's tables (≤ " << format_bytes(f.held_bound)
            << "), held during the DP: "
            << (f.together_fits ? "fits" : "may NOT fit (synth checks the built sizes after the build)") << "\n";
  if (f.smallest > f.limit) std::cout << "verdict      " << f.no_fit << "\n";
  if (!f.dp_fits) std::cout << "verdict      " << f.dp_refusal << "\n";
}

void run_info(const InfoOptions& options) {
  const Problem loaded = load_problem(options.problem);
  InfoFacts f;
  abstraction_size_facts(f, loaded, options);
  method_facts(f);
  dp_memory_facts(f);
  nlohmann::json j = info_json(f);
  if (!is_root()) return;
  if (options.build) {
    const Abstraction abs = build_abstraction(f.model, f.grid, f.inputs, f.problem.truncation_tolerance, f.limit);
    j["nonzeros"] = abs.nonzeros();
    j["max_truncated_mass"] = abs.max_truncated_mass();
  }
  if (options.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    print_size_text(f, j, options);
    print_memory_text(f);
  }
}

}  // namespace

void add_info_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<InfoOptions>();
  auto* sub = app.add_subcommand("info", "Sizes of a problem: cells, inputs, transitions, memory");
  sub->add_option("PROBLEM", options->problem, "problem file (TOML)")->required();
  sub->add_flag("--json", options->json, "print one JSON object on stdout");
  sub->add_flag("--build", options->build, "also build the exact abstraction and report its exact size");
  sub->add_option("--memory-limit", options->memory_limit_gib, "memory limit in GiB (default: 80 % of RAM)")
      ->check(CLI::PositiveNumber);
  sub->callback([options, &exit_code] {
    run_info(*options);
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
