// `mlsr info PROBLEM [--memory-limit GIB] [--build] [--json]`: the sizes of a problem
// before any heavy work (synth/report/info_report.hpp computes them; here they are printed,
// --json as to_json(InfoReport), the text lines from the same report).
#include <algorithm>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/mpi_session.hpp"
#include "common/core/memory.hpp"
#include "common/spec/problem.hpp"
#include "synth/report/info_report.hpp"

namespace mlsr::cli {
namespace {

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

// One line a layer: "layer 1      ε = 0.5, ellipsoid (D computed from layer 1), feedback none".
std::string layer_relations_text(const nlohmann::json& layer_relations) {
  std::ostringstream s;
  for (const nlohmann::json& l : layer_relations) {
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

// "auto" (synth/pipeline/relation_choice.hpp): the reason, then one line a candidate.
std::string relation_choice_text(const InfoReport& f) {
  if (!f.relation_choice) return "";
  std::ostringstream s;
  s << "relation     chosen by \"auto\": " << f.relation_choice->reason << "\n";
  for (const RelationCandidate& c : f.relation_choice->candidates)
    s << "  candidate  " << relation_candidate_text(c) << ": "
      << (c.feasible ? "score " + std::to_string(c.score) + ", " : std::string()) << c.verdict << "\n";
  return s.str();
}

struct InfoOptions {
  std::string problem;
  bool json = false;
  bool build = false;
  double memory_limit_gib = 0;
};

// The text lines of the sizes: problem, dimensions, cells, inputs, layers, relation, formula,
// abstraction, sweep, transitions and the abstraction's memory bounds.
void print_size_text(const InfoReport& f, const nlohmann::json& j, const InfoOptions& options) {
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
            << layer_relations_text(j["layer_relations"])
            << relation_choice_text(f)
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
  if (f.built_nonzeros) std::cout << " (built: " << *f.built_nonzeros << ")";
  std::cout << "\nmemory       ≤ " << format_bytes(f.size.bytes_bound) << " for the exact abstraction (limit "
            << format_bytes(f.limit) << (f.size.bytes_bound <= f.limit ? ")" : ", does NOT fit)")
            << (f.processes > 1 ? " per process of " + std::to_string(f.processes) : std::string()) << "\n";
  if (f.separable_bytes >= 0) std::cout << "             ≤ " << format_bytes(f.separable_bytes) << " separable\n";
  std::cout << "             ≤ " << format_bytes(f.snapped_bytes) << " snapped (tables and one sweep's workspace)\n";
  if (f.block_bytes >= 0) std::cout << "             ≤ " << format_bytes(f.block_bytes) << " block (rows of every block)\n";
}

// The text lines of the modes (blocks, seconds per sweep), the DP's memory and the verdicts.
void print_memory_text(const InfoReport& f) {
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
  InfoReport f = info_report(load_problem(options.problem), {options.memory_limit_gib, communicator()});
  if (!is_root()) return;
  if (options.build) add_built_size(f);
  const nlohmann::json j = to_json(f);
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
