// The whole synthesis pipeline (SPEC §1): problem → model, grid and DFA →
// abstraction M̂ (exact, separable, snapped or block) → similarity quantification
// (D or the box's w, δ_ij) → ε-labels of each layer's relation output set →
// multi-layered robust DP → PolicyTable (written to HDF5 by the caller). With a
// [reduction] the grid layers' similarity and R_r are quantified before the
// abstraction (they fix Û), and the labels use the composed output set.
// Files: synthesis_setup.cpp (the helpers below up to grid_input_box),
// prepare_synthesis.cpp, synthesis.cpp (synthesize_layers, synthesize),
// record_policy.cpp (make_policy_table).
//
// δ_ij come from the quantification (synth/relation/) unless the problem overrides
// them ([similarity] delta); an override is reported as such (it is the user's
// claim, not a computed guarantee).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/abstraction/abstraction_choice.hpp"
#include "common/logic/dfa.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "synth/relation/reduced_relation.hpp"
#include "synth/relation/similarity.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/pipeline/synthesis_dp.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {

// The DFA for a problem: its formula over its region names. Throws Error.
Dfa problem_dfa(const Problem& problem);

// The abstraction method the synthesis of this problem uses (auto resolved),
// with K = layers × active DFA states value vectors. memory_limit_bytes 0: default.
AbstractionChoice problem_abstraction_choice(const Problem& problem, const LinearModel& model, const Grid& grid,
                                             const Dfa& dfa, std::int64_t memory_limit_bytes = 0, int threads = 0);

// The similarity input (grid frame) of a problem and model. The deviation set is
// box[−g/2, g/2] for the exact, separable and block abstractions and box[−g, g] for
// the snapped one.
SimilarityInput similarity_input(const Problem& problem, const LinearModel& model, const Grid& grid,
                                 AbstractionMethod method = AbstractionMethod::exact);

// With a [reduction]: the reduced model, the problem of the grid of x_r (U not yet shrunk)
// and its model. Errors from the reduced model name the [reduction] keys.
struct ReducedSetup {
  ReducedModel model;
  Problem grid_problem;
};
ReducedSetup reduced_setup(const Problem& problem);

// The grid of a problem — with a [reduction] that of the reduced model x_r (U not yet shrunk
// by the interface) — its linear model and grid: the first stage of prepare_synthesis, also
// what `mlsr info` sizes. Errors name the problem file.
struct GridSetup {
  Problem grid_problem;
  LinearModel model;
  Grid grid;
  std::optional<ReducedSetup> reduced;  // with a [reduction]
};
GridSetup grid_setup(const Problem& problem);
// The model of the grid (full or reduced) with errors naming the reduction when reduced.
LinearModel grid_linear_model(const Problem& grid_problem, bool reduced);

// The reduction quantified for the grid's box enlarged by the layers' largest relation set
// (the grid layers' unit error set, ellipsoid or box, grid frame; bounding_half_widths in the
// state frame of x_r) and the actuator box U; and the box U_r of u_r that keeps
// u = u_r + Q x_r + K_r e in U (Error naming [inputs] when empty).
ReducedRelation quantify_reduction(const Problem& problem, const ReducedModel& model, const Problem& grid_problem,
                                   const LinearModel& grid_model, const ErrorSet& grid_set, double largest_epsilon);
Box interface_input_box(const Problem& problem, const ReducedModel& model, const ReducedRelation& relation);
// Û's box with a reduction: U_r (interface_input_box), shrunk by the grid layers' interface
// margin when they have one (u_r = û + K_ij (x_r − x̂) stays in U_r while the grid relation
// holds, SPEC §15); U_r itself without. Error naming interface.margin when that leaves nothing.
Box grid_input_box(const Problem& problem, const Box& reduced_inputs);

// synthesize = prepare_synthesis + synthesize_layers(problem.layers). Throws
// Error when the problem has no explicit layers ([layers_auto]: see layer_search.hpp).
Synthesis synthesize(const Problem& problem, const SynthesisOptions& options = {});

// The stages that do not depend on the layers' ε and covers: model, grid, DFA
// and the abstraction (method chosen and memory checked for
// problem.num_layers() layers). The result has no layers yet — but with a
// [reduction] it holds the similarity of problem.layers and R_r (quantified
// here: they fix Û), which synthesize_layers must then be given.
Synthesis prepare_synthesis(const Problem& problem, const SynthesisOptions& options = {});

// The layer stages on a prepared synthesis, replacing any previous layers:
// similarity (quantify_layers, unless `similarity` is given — it must be what
// quantify_layers returns for these layers), ε-labels, layer structure, δ and
// the DP; with options.upper_bound (a final synthesis, not a layer search's
// candidate) also the progress optimisation (synthesis.progress_slack > 0, one
// process) and the stored policy's bound within the verifier's horizon. Sets s.problem.layers = layers. seconds.total = abstraction + these stages.
void synthesize_layers(Synthesis& s, const std::vector<LayerSpec>& layers, const SynthesisOptions& options = {},
                       const LayerSimilarity* similarity = nullptr);

// The ε–δ trade-off of `mlsr run`: the self-pair δ(ε) (sweep_self_pair) of the
// synthesis's own similarity_input — as `mlsr quantify --sweep` builds it, so with
// the deviation set of the abstraction method used (snapped: box[−g, g]) and the
// problem's fixed D and λ grid if given — at `points` values of ε evenly spaced
// from a quarter of the smallest layer's ε to 1.5 × the largest.
std::vector<SweepPoint> tradeoff_sweep(const Synthesis& synthesis, int points);

// Everything the policy file holds, including the per-cell initial bounds.
PolicyTable make_policy_table(const Synthesis& synthesis);

}  // namespace mlsr
