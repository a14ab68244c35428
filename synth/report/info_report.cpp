// The report of `mlsr info` (synth/report/info_report.hpp): the facts in stages (the grid and the
// exact abstraction's size, the method, the DP's memory), then the one JSON of them.
#include "synth/report/info_report.hpp"

#include <algorithm>
#include <sstream>
#include <vector>

#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "common/core/memory.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/report/relation_choice_json.hpp"

namespace mlsr {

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
  return s;
}

namespace {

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

// The grid (with a [reduction] that of x_r, SPEC §12), the inputs and the exact abstraction's
// size; under mpirun the bounds are per process: those of the largest slab (docs/distributed.md).
void abstraction_size_facts(InfoReport& f, const Problem& loaded, const InfoRequest& request) {
  GridSetup setup = grid_setup(loaded);
  f.problem = std::move(setup.grid_problem);
  f.model = std::move(setup.model);
  f.grid = std::move(setup.grid);
  f.inputs = make_input_points(f.problem.input_space, f.problem.input_points);
  f.processes = request.comm ? request.comm->size() : 1;
  const double tolerance = f.problem.truncation_tolerance;
  f.size = estimate_abstraction_size(f.grid, f.model, f.inputs.rows(), tolerance);
  if (request.comm) {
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
  f.limit = request.memory_limit_gib > 0 ? static_cast<std::int64_t>(request.memory_limit_gib * (1 << 30))
                                         : default_memory_limit_bytes();
}

// The method the synthesis would choose, the bounds of every form of the abstraction and
// whether any fits.
void method_facts(InfoReport& f) {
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
void dp_memory_facts(InfoReport& f, Communicator* comm) {
  const SynthesisOptions synthesis_options;
  for (int r = 0; r < f.processes; ++r) {
    const std::optional<CellRange> slab =
        comm ? std::optional<CellRange>(slab_of(f.grid.cells, r, f.processes)) : std::nullopt;
    const DpMemoryInput here =
        dp_memory_bound({f.sized, f.model, f.grid, f.dfa, f.inputs, f.choice.method, slab, comm && r == 0},
                        f.dp_layers, synthesis_options);
    const DpMemory m = dp_memory(here);
    if (r == 0 || m.without_policy_steps() > f.dp.without_policy_steps()) {
      f.dp_input = here;
      f.dp = m;
    }
  }
  f.dp_refusal = dp_memory_refusal(f.problem.source_path, f.dp_input, f.limit, comm != nullptr);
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

nlohmann::json dp_memory_json(const InfoReport& f) {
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

}  // namespace

nlohmann::json to_json(const InfoReport& f) {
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
  if (f.relation_choice) j["relation_choice"] = relation_choice_json(*f.relation_choice);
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
  if (f.built_nonzeros) {
    j["nonzeros"] = *f.built_nonzeros;
    j["max_truncated_mass"] = f.built_max_truncated_mass;
  }
  return j;
}

InfoReport info_report(const Problem& loaded, const InfoRequest& request) {
  InfoReport f;
  abstraction_size_facts(f, loaded, request);
  method_facts(f);
  if (relation_is_auto(f.problem)) {
    // As prepare_synthesis: chosen with the method, which is chosen again for Û's box.
    f.relation_choice = choose_relation(f.problem, f.model, f.grid, f.choice.method);
    f.problem = with_relation(f.problem, f.relation_choice->winner());
    f.inputs = make_input_points(f.problem.input_space, f.problem.input_points);
    method_facts(f);
  }
  dp_memory_facts(f, request.comm);
  return f;
}

void add_built_size(InfoReport& f) {
  const Abstraction abs = build_abstraction(f.model, f.grid, f.inputs, f.problem.truncation_tolerance, f.limit);
  f.built_nonzeros = abs.nonzeros();
  f.built_max_truncated_mass = abs.max_truncated_mass();
}

}  // namespace mlsr
