// The JSON of an automatic relation choice (synth/pipeline/relation_choice.hpp), as `mlsr info
// --json` and `mlsr synth --json` print it under "relation_choice": shape_auto, feedback_auto,
// steps and steps_reason (T of the score), chosen (the winner's index), reason (one line),
// seconds, and per candidate: shape, feedback, margin (null without feedback), feasible, score,
// self_delta and label_kept (per layer), best_layer (1-based), failure and verdict.
#pragma once

#include <nlohmann/json.hpp>

#include "common/files/json_values.hpp"
#include "synth/pipeline/relation_choice.hpp"

namespace mlsr {

inline nlohmann::json relation_choice_json(const RelationChoice& c) {
  nlohmann::json candidates = nlohmann::json::array();
  for (const RelationCandidate& r : c.candidates) {
    const char* feedback = r.feedback == FeedbackMode::none ? "none" : r.feedback == FeedbackMode::optimised ? "optimised" : "given";
    candidates.push_back({{"shape", relation_shape_name(r.shape)},
                          {"feedback", feedback},
                          {"margin", r.margin.size() ? to_json(r.margin) : nlohmann::json(nullptr)},
                          {"feasible", r.feasible},
                          {"score", r.score},
                          {"self_delta", to_json(r.self_delta)},
                          {"label_kept", to_json(r.label_kept)},
                          {"best_layer", r.best_layer + 1},
                          {"failure", r.failure},
                          {"verdict", r.verdict}});
  }
  return {{"shape_auto", c.shape_auto}, {"feedback_auto", c.feedback_auto}, {"steps", c.steps},
          {"steps_reason", c.steps_reason}, {"chosen", c.chosen}, {"reason", c.reason},
          {"seconds", c.seconds}, {"candidates", candidates}};
}

}  // namespace mlsr
