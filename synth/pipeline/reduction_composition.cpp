// quantify_and_compose. See reduction_composition.hpp.
#include "synth/pipeline/reduction_composition.hpp"

#include <chrono>

namespace mlsr {

ReductionQuantification quantify_and_compose(const Problem& full_problem, const ReducedSetup& reduced,
                                             const LinearModel& grid_model, const LayerSimilarity& layers,
                                             const std::vector<double>& epsilon,
                                             std::optional<double> truncation_budget) {
  const auto start = std::chrono::steady_clock::now();
  Problem budgeted = full_problem;
  if (truncation_budget) budgeted.reduction->truncation = *truncation_budget;
  ReductionQuantification q;
  const double cover = budgeted.reduction->cover_epsilon.value_or(epsilon.front());
  const ErrorSet& grid_set = layers.set;
  q.relation = quantify_reduction(budgeted, reduced.model, reduced.grid_problem, grid_model, grid_set, cover);
  q.interface_inputs = interface_input_box(budgeted, reduced.model, q.relation);
  q.grid_inputs = grid_input_box(budgeted, q.interface_inputs);
  q.composed_delta = composed_delta(layers.delta, &q.relation);
  for (const double e : epsilon)
    q.composed_outputs.push_back(
        composed_output_set(output_set(grid_set, grid_model.C, e), &q.relation, reduced.model.C));
  q.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return q;
}

}  // namespace mlsr
