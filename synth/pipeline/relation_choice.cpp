// choose_relation (relation_choice.hpp): the candidates of "auto", each quantified as the
// synthesis would quantify it, scored by the self-pairs' δ over the task's steps and the
// ε-labels' shrink of the regions, and the simplest near-best one chosen.
#include "synth/pipeline/relation_choice.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "common/core/error.hpp"
#include "common/logic/decision_depth.hpp"
#include "common/spec/relation.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/relation/similarity.hpp"

namespace mlsr {

namespace {

// The fraction of the regions' widths (clipped to the output range of X) that the output set
// leaves on every axis, multiplied over the regions and axes.
double label_kept(const Problem& p, const OutputSet& out) {
  const Eigen::VectorXd mid = 0.5 * (p.state_space.lower + p.state_space.upper);
  const Eigen::VectorXd half = 0.5 * (p.state_space.upper - p.state_space.lower);
  const Eigen::VectorXd y_mid = p.model.C * mid, y_half = p.model.C.cwiseAbs() * half;
  double kept = 1.0;
  for (const Region& region : p.regions)
    for (Eigen::Index k = 0; k < y_mid.size(); ++k) {
      const double y_lo = y_mid(k) - y_half(k), y_hi = y_mid(k) + y_half(k);
      const double width = std::min(region.box.upper(k), y_hi) - std::max(region.box.lower(k), y_lo);
      if (!(width > 0.0)) continue;  // the region misses X's outputs on this axis: nothing to shrink
      const double rho = out.is_box ? out.radii(k) : out.radius;
      const double left = std::min(region.box.upper(k) - rho, y_hi) - std::max(region.box.lower(k) + rho, y_lo);
      kept *= std::max(0.0, left) / width;
    }
  return kept;
}

// T of the score: the DFA's decision depth, or the verifier's horizon for unbounded formulas.
void score_steps(const Problem& p, RelationChoice& c) {
  const std::optional<int> depth = decision_depth(problem_dfa(p));
  c.steps = depth ? *depth : static_cast<int>(std::min<std::int64_t>(p.verify.horizon, 1 << 30));
  c.steps_reason = depth ? "the formula's decision depth" : "verify.horizon (the formula is unbounded)";
}

// The candidates in order of simplicity (see the header): interfaces outer, shapes inner.
std::vector<RelationCandidate> candidates_of(const Problem& p) {
  std::vector<RelationShape> shapes{p.similarity_shape};
  if (p.similarity_shape_auto) shapes = {RelationShape::ellipsoid, RelationShape::box};
  std::vector<std::pair<FeedbackMode, Eigen::VectorXd>> interfaces{{p.interface.feedback, p.interface.margin}};
  if (p.interface.feedback_auto) {
    interfaces = {{FeedbackMode::none, Eigen::VectorXd()}};
    const Eigen::VectorXd half = 0.5 * (p.input_space.upper - p.input_space.lower);
    if (p.interface.margin.size() > 0) interfaces.emplace_back(FeedbackMode::optimised, p.interface.margin);
    else
      for (const double f : relation_margin_fractions) interfaces.emplace_back(FeedbackMode::optimised, f * half);
  }
  std::vector<RelationCandidate> out;
  for (const auto& [feedback, margin] : interfaces)
    for (const RelationShape shape : shapes) {
      RelationCandidate c;
      c.shape = shape;
      c.feedback = feedback;
      if (feedback != FeedbackMode::none) c.margin = margin;
      out.push_back(c);
    }
  return out;
}

// Quantifies one candidate as the synthesis would and scores it; a failure is recorded.
void score_candidate(RelationCandidate& c, const Problem& p, const LinearModel& model, const Grid& grid,
                     AbstractionMethod method, int steps) {
  const int L = p.num_layers();
  c.self_delta = Eigen::VectorXd::Ones(L);
  c.label_kept = Eigen::VectorXd::Zero(L);
  LayerSimilarity s;
  try {
    s = quantify_layers(similarity_input(with_relation(p, c), model, grid, method));
  } catch (const Error& e) {
    c.failure = e.what();
    return;
  }
  for (int i = 0; i < L; ++i) {
    c.self_delta(i) = s.delta(i, i);
    c.label_kept(i) = label_kept(p, output_set(s.set, model.C, p.layers[static_cast<size_t>(i)].epsilon));
    if (!(c.self_delta(i) < 1.0)) continue;
    const double score = std::pow(1.0 - c.self_delta(i), steps) * c.label_kept(i);
    if (!c.feasible || score > c.score) c.best_layer = i, c.score = score;
    c.feasible = true;
  }
  if (!c.feasible) c.failure = "every self-pair δ_ii is 1 (no relation of this shape and interface holds a layer)";
}

std::string number(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

// The verdicts and the one-line reason, once the winner is known.
void explain(RelationChoice& c, double best) {
  const RelationCandidate& w = c.winner();
  int dropped = 0;
  for (size_t k = 0; k < c.candidates.size(); ++k) {
    RelationCandidate& r = c.candidates[k];
    if (static_cast<int>(k) == c.chosen) r.verdict = "chosen";
    else if (!r.feasible) r.verdict = "failed: " + r.failure, ++dropped;
    else if (r.score < best - relation_score_tie)
      r.verdict = "lost: score " + number(r.score) + " below the best " + number(best) + " by more than " + number(relation_score_tie);
    else
      r.verdict = "lost the tie: within " + number(relation_score_tie) + " of the best, but " + relation_candidate_text(w) +
                  " is simpler";
  }
  const int i = w.best_layer;
  c.reason = relation_candidate_text(w) + ": score " + number(w.score) + " = (1 − δ_" + std::to_string(i + 1) +
             std::to_string(i + 1) + ")^T κ_" + std::to_string(i + 1) + " with δ = " + number(w.self_delta(i)) +
             ", κ = " + number(w.label_kept(i)) + ", T = " + std::to_string(c.steps) + " (" + c.steps_reason +
             "); the simplest within " + number(relation_score_tie) + " of the best score " + number(best) + " of " +
             std::to_string(c.candidates.size()) + " candidates (" + std::to_string(dropped) + " failed)";
}

}  // namespace

bool relation_is_auto(const Problem& problem) {
  return problem.similarity_shape_auto || problem.interface.feedback_auto;
}

std::string relation_candidate_text(const RelationCandidate& c) {
  std::string s = relation_shape_name(c.shape);
  s += c.feedback == FeedbackMode::none        ? ", feedback none"
       : c.feedback == FeedbackMode::optimised ? ", feedback optimised"
                                               : ", feedback given";
  if (c.margin.size() > 0) {
    std::ostringstream m;
    m << " (margin " << c.margin.transpose() << ")";
    s += m.str();
  }
  return s;
}

Problem with_relation(const Problem& problem, const RelationCandidate& c) {
  Problem p = problem;
  p.similarity_shape = c.shape;
  p.similarity_shape_auto = false;
  if (p.interface.feedback_auto) {
    p.interface.feedback_auto = false;
    p.interface.feedback = c.feedback;
    p.interface.margin = c.margin;
    p.interface.actuator = problem.input_space;  // U: "auto" keeps it whole until here
    if (c.feedback != FeedbackMode::none) {
      p.input_space.lower = problem.input_space.lower + c.margin;
      p.input_space.upper = problem.input_space.upper - c.margin;
    }
  }
  return p;
}

RelationChoice choose_relation(const Problem& problem, const LinearModel& model, const Grid& grid,
                               AbstractionMethod method) {
  ensure(!problem.reduction && !problem.layers.empty(), "choose_relation needs [[layers]] without [reduction]");
  RelationChoice c;
  c.shape_auto = problem.similarity_shape_auto;
  c.feedback_auto = problem.interface.feedback_auto;
  score_steps(problem, c);
  c.candidates = candidates_of(problem);
  double best = -1.0;
  for (RelationCandidate& r : c.candidates) {
    score_candidate(r, problem, model, grid, method, c.steps);
    if (r.feasible) best = std::max(best, r.score);
  }
  for (size_t k = 0; k < c.candidates.size() && c.chosen < 0; ++k)
    if (c.candidates[k].feasible && c.candidates[k].score >= best - relation_score_tie) c.chosen = static_cast<int>(k);
  if (c.chosen < 0) {
    std::string why;
    for (const RelationCandidate& r : c.candidates) why += "; " + relation_candidate_text(r) + ": " + r.failure;
    throw Error(problem.source_path + ": key '" + (c.shape_auto ? "similarity.shape" : "interface.feedback") +
                "': \"auto\" found no relation that holds a layer" + why +
                "; what would work: larger layers' epsilon, a finer grid, or a wider [inputs] box");
  }
  explain(c, best);
  return c;
}

}  // namespace mlsr
