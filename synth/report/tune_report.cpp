#include "synth/report/tune_report.hpp"

#include <cmath>
#include <vector>

#include "common/files/json_values.hpp"

namespace mlsr {

nlohmann::json to_json(const TuneReport& t) {
  const LayerSearchResult& r = *t.search;
  const EvaluatedConfiguration& w = r.configurations[static_cast<size_t>(r.winner)];
  nlohmann::json j;
  j["output"] = t.output;
  j["objective"] = r.objective_name;
  j["objective_value"] = w.objective;
  j["epsilon"] = w.epsilon;
  j["delta"] = to_json(w.delta);
  j["D"] = to_json(r.D);  // empty for a box relation
  j["shape"] = r.problem.similarity_shape == RelationShape::box ? "box" : "ellipsoid";
  if (r.box.size() > 0) j["box"] = values_of(r.box);
  j["num_layers"] = w.epsilon.size();
  j["configurations"] = r.configurations.size();
  j["seconds"] = r.seconds;
  j["budget_seconds"] = r.budget_seconds;
  j["budget_exhausted"] = r.budget_exhausted;
  j["mean_bound"] = w.mean_bound;
  if (!std::isnan(w.bound_at_initial_state) && t.initial_state) {
    j["initial_state"] = to_json(*t.initial_state);
    j["bound_at_initial_state"] = w.bound_at_initial_state;
  }
  if (!t.report.empty()) j["report"] = t.report;
  return j;
}

}  // namespace mlsr
