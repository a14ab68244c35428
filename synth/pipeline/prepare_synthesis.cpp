// prepare_synthesis (synthesis.hpp): the stages that do not depend on the layers — grid, DFA,
// the abstraction method and slab, the reduction's relation, and the abstraction itself with
// its memory checked before and after it is built.
#include "synth/pipeline/synthesis.hpp"

#include <cstdio>

#include "common/core/error.hpp"
#include "common/core/thread_count.hpp"
#include "synth/pipeline/checkpoint_stage.hpp"
#include "synth/pipeline/dp_memory.hpp"
#include "synth/pipeline/pipeline_stage.hpp"

namespace mlsr {

using pipeline::Clock;
using pipeline::memory_limit;
using pipeline::since;

namespace {

// stored_entries, max_truncated_mass and max_truncation_bound of the built abstraction.
void record_abstraction_figures(Synthesis& s) {
  std::visit(Overloaded{[&](const Abstraction& a) {
                          s.stored_entries = a.nonzeros();
                          s.max_truncated_mass = a.max_truncated_mass();
                          s.max_truncation_bound = a.max_truncation_bound();
                        },
                        [&](const SeparableAbstraction& a) {
                          s.stored_entries = a.factor_entries();
                          s.max_truncated_mass = a.max_truncated_mass;
                          s.max_truncation_bound = a.max_truncation_bound;
                        },
                        [&](const SnappedAbstraction& a) {
                          s.stored_entries = static_cast<std::int64_t>(a.target.size());
                          // Per-entry truncation is not tracked; the union bound is the only figure.
                          s.max_truncated_mass = a.max_truncation_bound;
                          s.max_truncation_bound = a.max_truncation_bound;
                        },
                        [&](const BlockAbstraction& a) {
                          s.stored_entries = a.stored_entries();
                          s.max_truncated_mass = a.max_truncated_mass;
                          s.max_truncation_bound = a.max_truncation_bound;
                        }},
             s.abstraction);
}

}  // namespace

namespace {

// The slab of this rank (distributed) and the abstraction method: auto sees the memory of all
// ranks together (the choice is the same on every rank).
void choose_method(Synthesis& s, std::int64_t limit, Communicator* comm) {
  const Problem& gp = s.grid_problem;
  if (comm) {
    if (gp.gauss_seidel)
      throw Error(gp.source_path + ": key 'synthesis.sweep': \"gauss-seidel\" is serial; a distributed run "
                  "(mpirun) needs \"jacobi\" (the default)");
    s.slab = slab_of(s.grid.cells, comm->rank(), comm->size());
  }
  s.choice = problem_abstraction_choice(gp, s.model, s.grid, s.dfa, comm ? limit * comm->size() : limit, s.threads);
}

// shape or feedback "auto": the relation chosen on the grid (relation_choice.hpp) and named in
// the problem, before anything depends on it; the method again when Û's box changed.
void choose_relation_stage(Synthesis& s, std::int64_t limit, Communicator* comm, bool progress) {
  const auto t = Clock::now();
  s.relation_choice = choose_relation(s.grid_problem, s.model, s.grid, s.choice.method);
  const RelationCandidate& winner = s.relation_choice->winner();
  s.problem = with_relation(s.problem, winner);
  const Box before = s.grid_problem.input_space;
  s.grid_problem = with_relation(s.grid_problem, winner);
  if (s.grid_problem.input_space.lower != before.lower || s.grid_problem.input_space.upper != before.upper)
    choose_method(s, limit, comm);
  s.relation_choice->seconds = since(t);
  if (progress) std::fprintf(stderr, "mlsr: relation (auto): %s, %.2f s\n", s.relation_choice->reason.c_str(), since(t));
}

// With a [reduction]: the grid layers' similarity (its D fixes the box of x_r the reduction
// covers), the reduction's relation, and Û (U shrunk by the interface) in s.grid_problem —
// all before the abstraction is built.
void quantify_reduction_stage(Synthesis& s, const Problem& problem, const ReducedSetup& reduced,
                              const SynthesisOptions& options) {
  const Problem& gp = s.grid_problem;
  const auto ts = Clock::now();
  if (gp.layers.empty())
    throw Error(problem.source_path + ": [reduction] needs [[layers]] or [layers_auto] (the layer search)");
  s.similarity = quantify_layers(similarity_input(gp, s.model, s.grid, s.choice.method));
  ReductionRecord record;
  record.model = reduced.model;
  record.cover_epsilon = problem.reduction->cover_epsilon.value_or(gp.layers.front().epsilon);
  record.cover_set = s.similarity.set;
  record.relation = quantify_reduction(problem, reduced.model, gp, s.model, record.cover_set, record.cover_epsilon);
  record.input_lower = problem.input_space.lower;
  record.input_upper = problem.input_space.upper;
  // U_r for u_r; with a grid interface u_r = û + K_ij (x_r − x̂): Û is U_r shrunk by its margin,
  // and U_r is the box the grid controller's applied input stays in (its "actuator", SPEC §15).
  const Box reduced_inputs = interface_input_box(problem, reduced.model, record.relation);
  s.grid_problem.input_space = grid_input_box(problem, reduced_inputs);
  if (problem.interface.feedback != FeedbackMode::none) s.grid_problem.interface.actuator = reduced_inputs;
  s.reduction = std::move(record);
  s.seconds.similarity = since(ts);
  if (options.progress)
    std::fprintf(stderr, "mlsr: reduction (%s, r = %d): ε_r = %.6g, δ_r = %.3g, %d SDPs, %.2f s\n",
                 reduced.model.method.c_str(), reduced.model.reduced_dim(), s.reduction->relation.epsilon,
                 s.reduction->relation.delta, s.reduction->relation.sdp_solves, s.seconds.similarity);
}

// The abstraction of s.choice.method (errors name the method) and its figures (this rank's
// slab when distributed: reduce_abstraction_figures sums or maximises them over the ranks).
void build_chosen_abstraction(Synthesis& s, std::int64_t limit) {
  const Problem& gp = s.grid_problem;
  const double tolerance = gp.truncation_tolerance;
  try {
    switch (s.choice.method) {
      case AbstractionMethod::separable:
        s.abstraction =
            build_separable_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab, s.choice.separable, s.threads);
        break;
      case AbstractionMethod::block:
        s.abstraction = build_block_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab, s.threads);
        break;
      case AbstractionMethod::snapped:
        s.abstraction = build_snapped_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab, s.threads);
        break;
      default:
        s.abstraction = build_abstraction(s.model, s.grid, s.inputs, tolerance, limit, s.slab, s.threads);
    }
    record_abstraction_figures(s);
  } catch (const Error& e) {
    throw Error(gp.source_path + ": abstraction.method = \"" + abstraction_method_name(s.choice.method) +
                    "\": " + e.what(),
                e.kind());
  }
}

// The figures of the whole abstraction: the maxima and the sum over the slabs.
void reduce_abstraction_figures(Synthesis& s, Communicator* comm) {
  if (comm) {
    double maxima[2] = {s.max_truncated_mass, s.max_truncation_bound};
    comm->max(maxima, 2);
    s.max_truncated_mass = maxima[0];
    s.max_truncation_bound = maxima[1];
    // Each rank stores its slab's rows (exact, snapped); the separable factors and the block
    // rows are whole on every rank.
    if (s.choice.method != AbstractionMethod::separable && s.choice.method != AbstractionMethod::block)
      comm->sum(&s.stored_entries, 1);
  }
}

}  // namespace

Synthesis prepare_synthesis(const Problem& problem, const SynthesisOptions& options) {
  const auto start = Clock::now();
  Synthesis s;
  s.problem = problem;
  s.threads = thread_count(options.threads);
  GridSetup setup = grid_setup(problem);
  s.grid_problem = std::move(setup.grid_problem);
  s.model = std::move(setup.model);
  s.grid = std::move(setup.grid);
  const Problem& gp = s.grid_problem;

  auto t = Clock::now();
  s.dfa = problem_dfa(gp);
  s.seconds.dfa = since(t);

  // The abstraction first: a refused method or size is reported before the ε-labels' work.
  t = Clock::now();
  const std::int64_t limit = memory_limit(options);
  Communicator* comm = options.communicator;
  choose_method(s, limit, comm);
  if (relation_is_auto(problem)) choose_relation_stage(s, limit, comm, options.progress);
  if (setup.reduced) quantify_reduction_stage(s, problem, *setup.reduced, options);
  s.inputs = make_input_points(gp.input_space, gp.input_points);
  // The DP's own arrays come on top of the abstraction; refuse before anything large is
  // allocated (with bounds of the fast modes' buffers; again below with the built
  // abstraction's own sizes, and in synthesize_layers for the layers and settings used).
  check_dp_memory(s, dp_memory_input(s, gp.num_layers(), options, false), limit);
  build_chosen_abstraction(s, limit);
  if (!options.checkpoint_dir.empty()) test_stop_point("abstraction");  // a kill before any checkpoint exists
  check_dp_memory(s, dp_memory_input(s, gp.num_layers(), options, true), limit);
  reduce_abstraction_figures(s, comm);
  s.seconds.abstraction = since(t);
  if (options.progress)
    std::fprintf(stderr, "mlsr: abstraction (%s): %lld cells × %d inputs, %lld stored entries, %.2f s\n",
                 s.choice.reason.c_str(), static_cast<long long>(s.grid.num_cells), static_cast<int>(s.inputs.rows()),
                 static_cast<long long>(s.stored_entries), s.seconds.abstraction);

  s.seconds.preparation = s.seconds.total = since(start);
  return s;
}

}  // namespace mlsr
