#include "synth/report/tune_report.hpp"

#include <cmath>
#include <vector>

#include "common/files/json_values.hpp"

namespace mlsr {
namespace {

// A number, or null when it is NaN (JSON has no NaN).
nlohmann::json number_or_null(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

nlohmann::json variants_json(const VariantSearchResult& r) {
  nlohmann::json vs = nlohmann::json::array();
  for (const TriedVariant& v : r.variants) {
    nlohmann::json j;
    j["shape"] = v.shape;
    j["feedback"] = v.feedback;
    if (v.margin > 0.0) j["margin_fraction"] = v.margin;
    j["method"] = v.method.empty() ? "as in the file" : v.method;
    j["status"] = v.status;
    j["score"] = v.score;
    j["order"] = v.order;
    if (!v.reason.empty()) j["reason"] = v.reason;
    if (v.status == "winner" || v.status == "evaluated") j["objective"] = v.objective;
    j["seconds"] = v.seconds;
    j["budget_seconds"] = v.budget_seconds;
    j["sweeps"] = v.sweeps;
    j["configurations"] = v.configurations;
    j["stopped_early"] = v.stopped_early;
    vs.push_back(j);
  }
  return vs;
}

nlohmann::json candidates_json(const LayerSearchResult& r) {
  nlohmann::json cs = nlohmann::json::array();
  for (const EvaluatedConfiguration& c : r.configurations) {
    nlohmann::json j;
    j["stage"] = c.stage;
    j["epsilon"] = c.epsilon;
    j["evaluated"] = c.evaluated;
    j["objective"] = c.objective;
    j["upper_objective"] = number_or_null(c.upper_objective);
    j["stopped_early"] = c.stopped_early;
    j["seconds"] = c.seconds;
    j["sweeps"] = c.sweeps;
    if (!c.failure.empty()) j["failure"] = c.failure;
    cs.push_back(j);
  }
  return cs;
}

}  // namespace

nlohmann::json to_json(const TuneReport& t) {
  const LayerSearchResult& r = *t.search;
  const EvaluatedConfiguration& w = r.configurations[static_cast<size_t>(r.winner)];
  nlohmann::json j;
  j["output"] = t.output;
  j["objective"] = r.objective_name;
  j["objective_value"] = w.objective;
  j["epsilon"] = w.epsilon;
  j["layers_requested"] = t.layers_requested == 0 ? nlohmann::json("auto") : nlohmann::json(t.layers_requested);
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
  j["total_sweeps"] = r.total_sweeps;
  if (t.variants) {
    j["variants"] = variants_json(*t.variants);
    j["winner_variant"] = t.variants->winner;
    j["seconds"] = t.variants->seconds;
    j["budget_seconds"] = t.variants->budget_seconds;
    j["total_sweeps"] = t.variants->total_sweeps;
    j["candidates"] = candidates_json(r);
  }
  return j;
}

int requested_layer_count(const Problem& input) { return input.layers_auto ? input.layers_auto->count : 2; }

}  // namespace mlsr
