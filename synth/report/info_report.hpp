// The report of `mlsr info` and `mlsr.Problem.info()` (docs/python.md): the sizes of a problem
// before any heavy work — dimensions, cells, inputs, DFA states, the abstraction method the
// synthesis would use (auto resolved, with its reason and work per DP sweep), transitions, the
// memory each form of the abstraction needs and the dynamic program's memory (the bound the
// synthesis checks before it builds anything, synth/pipeline/dp_memory.hpp). One struct, one
// JSON: the command line prints to_json(InfoReport) and Python converts it, so both say the same.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/abstraction_choice.hpp"
#include "common/core/communicator.hpp"
#include "common/logic/dfa.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/model/slab_partition.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/relation_choice.hpp"

namespace mlsr {

struct InfoRequest {
  double memory_limit_gib = 0;  // 0: the default limit (80 % of RAM)
  // Under mpirun the bounds are per process: those of the largest slab (docs/distributed.md).
  Communicator* comm = nullptr;
};

// The facts of `mlsr info`, computed before anything is printed.
struct InfoReport {
  Problem problem;  // the grid's problem (with a [reduction], that of x_r)
  LinearModel model;
  Grid grid;
  Eigen::MatrixXd inputs;
  int processes = 1;
  std::optional<CellRange> largest;  // under mpirun: the largest slab
  AbstractionSize size;
  std::int64_t limit = 0;
  Dfa dfa;
  int dp_layers = 0;
  Problem sized;  // the problem with dp_layers layers
  AbstractionChoice choice;
  int active = 0;
  std::int64_t separable_bytes = -1, snapped_bytes = -1, block_bytes = -1;  // -1: n/a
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
  // shape or feedback "auto" (synth/pipeline/relation_choice.hpp): the candidates and the one
  // chosen, as the synthesis chooses it; `problem` and `sized` then name the chosen relation.
  std::optional<RelationChoice> relation_choice;
  // `--build` (add_built_size): the exact abstraction's stored entries and largest truncated mass.
  std::optional<std::int64_t> built_nonzeros;
  double built_max_truncated_mass = 0.0;
};

InfoReport info_report(const Problem& loaded, const InfoRequest& request = {});

// Builds the exact abstraction and records its real size (`mlsr info --build`).
void add_built_size(InfoReport& report);

// The grid layers' relation (SPEC §15) and interface in one line, e.g. "ellipsoid (D computed
// from layer 1), interface u = û" (the JSON's "relation").
std::string relation_line(const Problem& problem);

nlohmann::json to_json(const InfoReport& report);

}  // namespace mlsr
