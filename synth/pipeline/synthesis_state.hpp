// The state of a synthesis (synth/pipeline/synthesis.hpp runs the pipeline that fills it): the options,
// the timings and the Synthesis itself — the problem, the grid's model and grid, the built
// abstraction, the DFA, the layers' labels, similarity and δ, and the DP's result. Its own
// header so that the stages working on it (synth/pipeline/dp_memory.hpp, synth/pipeline/distributed_dp.cpp,
// synth/pipeline/synthesis_dp.hpp) do not include the pipeline that calls them.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction_choice.hpp"
#include "common/core/communicator.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "common/reduction/reduction.hpp"
#include "common/model/slab_partition.hpp"
#include "synth/dp/built_abstraction.hpp"
#include "synth/dp/horizon_bound.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/progress_policy.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/relation_choice.hpp"
#include "synth/relation/similarity.hpp"

namespace mlsr {

struct SynthesisOptions {
  std::int64_t memory_limit_bytes = 0;  // 0: default (80 % of RAM)
  bool progress = false;                // progress lines on stderr
  // DP solver switches (docs/solver.md); the defaults are the certified solver with
  // extrapolation. Benchmarks and tests turn them off to compare with the old solver.
  bool extrapolate = true;
  bool force_policy_evaluation = false;
  bool policy_steps = true;  // GMRES policy steps (RobustDpSettings::policy_steps)
  std::int64_t max_iterations = 0;      // 0: the problem's synthesis.max_iterations
  // The interval check (a certified upper bound and the gap, docs/solver.md). The layer
  // search turns it off for its candidates and on for the winner's final synthesis.
  bool upper_bound = true;
  // The interval check alone, for a layer search's candidate (its early stop, synth/search/
  // early_stop.cpp): without the final synthesis's horizon bound and progress optimisation.
  bool interval_check = false;
  int interval_check_rounds = 0;  // > 0: the interval check's most sweeps (RobustDpSettings::upper_rounds)
  // A distributed run (docs/distributed.md; not owned): this rank builds and solves its slab
  // only; memory_limit_bytes is then per rank. After synthesize only rank 0 holds the whole
  // value and policy arrays (dp); the other ranks' dp arrays are empty.
  Communicator* communicator = nullptr;
  // Checkpoints of the final synthesis's DP in one process (synth/pipeline/checkpoint_stage.hpp,
  // docs/checkpoint.md): the folder ("" none) and the seconds between two of them.
  std::string checkpoint_dir;
  double checkpoint_every = 300.0;
  // In-memory DP hooks of one process without checkpoint_dir (not owned; the layer search's
  // probe keeps a phase-1 state and its candidate's full DP resumes from it: synth/search/early_stop.cpp).
  const DpCheckpoint* dp_hooks = nullptr;
  // The most OpenMP threads of this synthesis (≤ 0: omp_get_max_threads() of the calling thread),
  // passed to every parallel region (common/core/thread_count.hpp); OpenMP's own count is never set.
  int threads = 0;
};

struct SynthesisTimings {
  double abstraction = 0, dfa = 0, similarity = 0, dp = 0, total = 0;
  double labels = 0;       // ε-labels and layer structure
  double preparation = 0;  // prepare_synthesis (model, grid, DFA, abstraction)
};

struct Synthesis {
  Problem problem;
  int threads = 1;  // thread_count(SynthesisOptions::threads), set by prepare_synthesis
  // The problem of the grid: `problem` itself, or with a [reduction] the problem of x_r
  // (reduced_grid_problem, Û in U shrunk by the interface's worst case).
  Problem grid_problem;
  std::optional<ReductionRecord> reduction;
  // shape or feedback "auto" (relation_choice.hpp): the candidates and the one chosen; problem and
  // grid_problem then name the chosen relation explicitly.
  std::optional<RelationChoice> relation_choice;
  LinearModel model;
  Grid grid;
  AbstractionChoice choice;            // the method used (never auto) and why
  BuiltAbstraction abstraction;        // the one of choice.method (synth/dp/built_abstraction.hpp)
  Eigen::MatrixXd inputs;              // Û
  std::int64_t stored_entries = 0;     // transitions (exact) or factor / kernel entries
  double max_truncated_mass = 0.0, max_truncation_bound = 0.0;
  Dfa dfa;
  std::vector<EpsilonSuccessors> successors;  // per layer
  LayerSimilarity similarity;
  Eigen::MatrixXd delta;  // used by the DP (computed or overridden)
  bool delta_overridden = false;
  LayerStructure layers;
  RobustDpResult dp;
  ProgressSummary progress;  // the progress optimisation after the bound (synthesis.progress_slack > 0)
  // The stored policy's bound within the verifier's horizon (synth/dp/horizon_bound.hpp); horizon 0
  // when not computed (the layer search's candidates).
  HorizonBound horizon;
  std::optional<CellRange> slab;  // distributed: this rank's cells (abstraction and successors are the slab's)
  std::int64_t halo_bytes = 0;    // distributed: bytes received by all ranks per halo exchange (one per sweep)
  SynthesisTimings seconds;
  std::vector<std::string> warnings;

  // The abstraction as one mode; an Error (internal) when the synthesis built another.
  const Abstraction& exact() const { return built_as<Abstraction>(abstraction); }
  const SeparableAbstraction& separable() const { return built_as<SeparableAbstraction>(abstraction); }
  const SnappedAbstraction& snapped() const { return built_as<SnappedAbstraction>(abstraction); }
  const BlockAbstraction& block() const { return built_as<BlockAbstraction>(abstraction); }
};

}  // namespace mlsr
