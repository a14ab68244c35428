// search_variants: the outer search of `mlsr tune` (variant_search.hpp): the variants, their
// screen (no DP), and the layer search of each one left, within one budget.
#include "synth/search/variant_search.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>
#include <limits>
#include <memory>
#include <sstream>

#include <toml++/toml.h>

#include "common/abstraction/block_abstraction.hpp"
#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/search/curve_score.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/search_text.hpp"

namespace mlsr {
namespace {

using Clock = std::chrono::steady_clock;

// The interface margins tried, as fractions of each input axis's half range.
constexpr double margin_fractions[] = {0.1, 0.9};
// A variant's margin value meaning "the file's own interface, as written".
constexpr double file_margin = -1.0;
// The share of the budget left that the next variant (in score order) may use.
constexpr double first_share = 0.5;

const char* shape_name(RelationShape s) { return s == RelationShape::box ? "box" : "ellipsoid"; }
const char* feedback_name(FeedbackMode f) {
  return f == FeedbackMode::optimised ? "optimised" : f == FeedbackMode::given ? "given" : "none";
}

std::string variant_key(const TriedVariant& v) {
  std::ostringstream k;
  k << v.shape << "|" << v.feedback << "|" << v.margin << "|" << v.method;
  return k.str();
}

// The problem's input box U: [inputs] itself, or the actuator box of an interface.
Box actuator_box(const Problem& p) { return p.interface.feedback == FeedbackMode::none ? p.input_space : p.interface.actuator; }

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

toml::table& table_in(toml::table& root, const char* name) {
  if (!root.contains(name)) root.insert(name, toml::table{});
  return *root[name].as_table();
}

}  // namespace

std::vector<TriedVariant> problem_variants(const Problem& problem) {
  std::vector<TriedVariant> out;
  TriedVariant own;
  own.shape = shape_name(problem.similarity_shape);
  own.feedback = feedback_name(problem.interface.feedback);
  own.margin = problem.interface.feedback == FeedbackMode::none ? 0.0 : file_margin;
  own.status = "not run";
  out.push_back(own);
  const Box u = actuator_box(problem);
  const bool inputs_range = u.lower.size() > 0 && ((u.upper - u.lower).array() > 0.0).all() && problem.model.B.size() > 0 &&
                            problem.model.B.cwiseAbs().maxCoeff() > 0.0;
  // The file's method (auto: the tightest mode that fits, e.g. separable for a diagonal A), and
  // the snapped mode (deviation set ±g instead of ±g/2: cheaper sweeps, larger δ) where the model
  // splits into ≥ 2 blocks and the file does not name it already.
  std::vector<std::string> methods = {""};
  const Eigen::MatrixXd covariance = problem.model.Bw * problem.model.noise_cov * problem.model.Bw.transpose();
  if (problem.model.A.rows() >= 2 && find_blocks(problem.model.A, covariance).size() >= 2 &&
      problem.abstraction_method != AbstractionMethod::snapped)
    methods = {"", "snapped"};
  for (const std::string& method : methods)
    for (const char* shape : {"ellipsoid", "box"}) {
      std::vector<std::pair<std::string, double>> interfaces = {{"none", 0.0}};
      if (inputs_range)
        for (double f : margin_fractions) interfaces.emplace_back("optimised", f);
      for (const auto& [feedback, margin] : interfaces) {
        TriedVariant v;
        v.shape = shape;
        v.feedback = feedback;
        v.margin = margin;
        v.method = method;
        v.status = "not run";
        bool duplicate = false;
        for (const TriedVariant& w : out) duplicate = duplicate || variant_key(w) == variant_key(v);
        if (!duplicate) out.push_back(v);
      }
    }
  return out;
}

Problem variant_problem(const Problem& problem, const TriedVariant& v, double budget) {
  toml::table root = toml::parse(problem.source_text, problem.source_path);
  toml::table& similarity = table_in(root, "similarity");
  if (v.shape == "box") {
    similarity.insert_or_assign("shape", std::string("box"));
    similarity.erase("D");
  } else {
    similarity.erase("shape");
    similarity.erase("box");
    if (v.feedback == "optimised") similarity.erase("D");  // computed together with K
  }
  if (v.feedback == "none") {
    root.erase("interface");
  } else if (v.margin != file_margin) {
    const Box u = actuator_box(problem);
    toml::array margin;
    for (Eigen::Index a = 0; a < u.lower.size(); ++a) margin.push_back(v.margin * 0.5 * (u.upper(a) - u.lower(a)));
    toml::table interface;
    interface.insert("feedback", v.feedback);
    interface.insert("margin", margin);
    root.insert_or_assign("interface", interface);
  }
  if (!v.method.empty()) table_in(root, "abstraction").insert_or_assign("method", v.method);
  if (root.contains("layers") || !root.contains("layers_auto")) {
    root.erase("layers");
    toml::table a;
    a.insert("count", 2);
    a.insert("objective", std::string(problem.initial_state ? "initial_state" : "mean"));
    root.insert_or_assign("layers_auto", a);
  }
  table_in(root, "layers_auto").insert_or_assign("budget_seconds", budget);
  std::ostringstream text;
  text << toml::toml_formatter(root, toml::toml_formatter::default_flags & ~toml::format_flags::allow_literal_strings) << "\n";
  return parse_problem(text.str(), problem.source_path);
}

namespace {

// A variant's screen: its problem prepared and its ε–δ curve (no DP), the output radii per unit ε.
// Its prepared layer search is kept for the run (the abstraction and the curve are not computed
// twice); `problem` outlives `search`, which refers to it.
struct Screened {
  bool feasible = false;
  std::optional<AbstractionMethod> method;  // resolved by its prepare
  Eigen::VectorXd radii;
  std::unique_ptr<Problem> problem;
  std::unique_ptr<layer_search::Search> search;
};

// The variant's cheap score (relation_choice.hpp's, on its ε–δ curve): the best over feasible
// curve points of (1 − δ)^T · κ(ε). It only orders the variants (which runs first, with the
// larger share); no bound rests on it.
double variant_score(const Problem& p, const TriedVariant& v, const Screened& s, int steps) {
  double best = 0.0;
  for (const SweepPoint& q : v.curve)
    if (q.feasible)
      best = std::max(best, layer_search::curve_point_score(p, q.epsilon, q.delta, s.radii, steps));
  return best;
}

Screened screen_variant(const Problem& problem, TriedVariant& v, const LayerSearchOptions& options) {
  Screened s;
  const auto t = Clock::now();
  try {
    s.problem = std::make_unique<Problem>(variant_problem(problem, v, std::numeric_limits<double>::max()));
    LayerSearchOptions o = options;
    o.synthesis.progress = false;
    s.search = std::make_unique<layer_search::Search>(*s.problem, o);
    layer_search::Search& search = *s.search;
    search.screen();
    s.method = search.method();
    v.curve = search.partial().sweep;
    s.radii = search.output_radii();
    for (const SweepPoint& q : v.curve) s.feasible = s.feasible || q.feasible;
    if (!s.feasible) {
      std::ostringstream m;
      m << "no ε on [" << layer_search::format(search.partial().epsilon_low) << ", "
        << layer_search::format(search.partial().epsilon_high) << "] has a feasible self-pair (LMI infeasible)";
      v.reason = m.str();
    }
  } catch (const Error& e) {
    if (e.kind() != ErrorKind::bad_input) throw;
    v.reason = e.what();
  }
  if (!s.feasible) {
    v.status = "infeasible";
    s.search.reset();
  }
  v.seconds += seconds_since(t);
  return s;
}

// u's curve matches or beats every feasible point of v's: a δ no larger with labels shrunk no
// more on every output axis.
bool dominates(const TriedVariant& u, const Screened& su, const TriedVariant& v, const Screened& sv) {
  for (const SweepPoint& p : v.curve) {
    if (!p.feasible) continue;
    bool matched = false;
    for (const SweepPoint& q : u.curve)
      matched = matched || (q.feasible && q.delta <= p.delta &&
                            ((q.epsilon * su.radii).array() <= (p.epsilon * sv.radii).array()).all());
    if (!matched) return false;
  }
  return true;
}

// Marks every feasible variant dominated by another of the same interface and mode (ties: the
// earlier one stays).
void screen_out_dominated(std::vector<TriedVariant>& vs, const std::vector<Screened>& ss) {
  for (size_t i = 0; i < vs.size(); ++i) {
    if (!ss[i].feasible) continue;
    for (size_t j = 0; j < vs.size() && vs[i].status != "screened out"; ++j) {
      if (j == i || !ss[j].feasible || vs[j].status == "screened out") continue;
      if (vs[j].feedback != vs[i].feedback || vs[j].margin != vs[i].margin || vs[j].method != vs[i].method) continue;
      if (!dominates(vs[j], ss[j], vs[i], ss[i]) || (j > i && dominates(vs[i], ss[i], vs[j], ss[j]))) continue;
      vs[i].status = "screened out";
      vs[i].reason = "its ε–δ curve is dominated by variant " + std::to_string(j) + " (" + vs[j].shape +
                     ", same interface and mode): a δ no larger with labels shrunk no more at every feasible ε";
    }
  }
}

std::string describe(const TriedVariant& v) {
  std::ostringstream m;
  m << v.shape << ", feedback " << v.feedback;
  if (v.margin > 0.0) m << " (margin " << v.margin << " of the half input range)";
  if (v.margin == file_margin) m << " (the file's)";
  m << ", method " << (v.method.empty() ? "the file's" : v.method);
  return m.str();
}

// One variant's layer search with `budget` seconds, on its screen's prepared search (then freed);
// true when it beats `best`.
bool run_variant(const Problem& problem, TriedVariant& v, Screened& screened, double budget,
                 const VariantSearchOptions& options, VariantSearchResult& out) {
  const auto t = Clock::now();
  v.budget_seconds = budget;
  LayerSearchOptions o = options.layers;
  o.early_stop = options.early_stop;
  o.stop_below = options.early_stop && out.winner >= 0 ? out.variants[static_cast<size_t>(out.winner)].objective : 0.0;
  o.abandon_below_single = options.early_stop ? out.best_single : 0.0;
  o.refuse_small_budget = false;
  bool better = false;
  try {
    Problem p = variant_problem(problem, v, budget);
    LayerSearchResult r;
    if (screened.search) {
      screened.search->restart(o, budget);
      r = screened.search->run();
    } else {
      r = search_layers(p, o);
    }
    screened.search.reset();
    v.configurations = r.configurations.size();
    v.sweeps = r.total_sweeps;
    for (const auto& c : r.configurations) v.stopped_early += c.stopped_early ? 1 : 0;
    out.best_single = std::max(out.best_single, r.best_single);
    if (r.abandoned) {
      v.status = "abandoned";
      v.reason = r.abandoned_reason;
    } else {
      v.status = "evaluated";
      v.objective = r.configurations[static_cast<size_t>(r.winner)].objective;
      better = out.winner < 0 || v.objective > out.variants[static_cast<size_t>(out.winner)].objective;
      if (better) {
        out.best = std::move(r);
        out.input = std::move(p);
      }
    }
  } catch (const Error& e) {
    if (e.kind() != ErrorKind::bad_input) throw;
    v.status = "infeasible";
    v.reason = e.what();
  }
  v.seconds += seconds_since(t);
  out.total_sweeps += v.sweeps;
  return better;
}

// auto chooses the method for the search's largest layer count: where that falls back to
// snapped (bas4d: the block DP of 2 layers is over auto's time budget), the file's-method
// variants would repeat the snapped ones, so they name the block mode instead (its deviation
// set ±g/2 is what the tight mode offers; bas4d_box_block.toml: 0.9656 against snapped 0.8819).
void resolve_automatic_method(const Problem& problem, std::vector<TriedVariant>& vs, const LayerSearchOptions& options) {
  const bool has_snapped = std::any_of(vs.begin(), vs.end(), [](const TriedVariant& v) { return v.method == "snapped"; });
  if (problem.abstraction_method != AbstractionMethod::automatic || !has_snapped) return;
  TriedVariant own = vs.front();
  const Screened s = screen_variant(problem, own, options);
  if (!s.method || *s.method != AbstractionMethod::snapped) return;
  for (TriedVariant& v : vs)
    if (v.method.empty()) v.method = "block";
}

// The winner's objective from its synthesis (the same function before and after a top-up).
double synthesis_objective(const Synthesis& s, const Problem& input) {
  const PolicyTable t = make_policy_table(s);
  return layer_search::objective_with_values(t, t.value, input);
}

// The winner's final DP stopped at its sweep cap while time is left (the later variants ended
// early): the written problem is synthesised again with the sweeps the time left affords — the
// same deterministic DP, run longer: every iterate is a certified lower bound — and taken when
// its objective is higher; the written file then states that cap (`mlsr synth` reproduces it).
void top_up_winner(VariantSearchResult& out, double left, const VariantSearchOptions& options) {
  LayerSearchResult& r = out.best;
  EvaluatedConfiguration& f = r.configurations[static_cast<size_t>(r.winner)];
  const RobustDpResult& dp = r.synthesis.dp;
  const std::int64_t limit = options.layers.synthesis.max_iterations > 0 ? options.layers.synthesis.max_iterations
                                                                          : out.input.max_iterations;
  if (dp.converged || dp.sweeps() <= 0 || !(r.synthesis.seconds.dp > 0.0) || r.problem.max_iterations >= limit) return;
  const double per_sweep = r.synthesis.seconds.dp / static_cast<double>(dp.sweeps());
  const auto affordable = static_cast<std::int64_t>(0.8 * left / per_sweep);
  const std::int64_t cap = std::min(limit, affordable);
  if (cap < r.problem.max_iterations + r.problem.max_iterations / 4) return;
  LayerSearchResult longer_result = r;  // the problem text with the new cap
  longer_result.problem.max_iterations = cap;
  longer_result.problem.source_text = tuned_problem_text(out.input, longer_result);
  const Problem written = parse_problem(longer_result.problem.source_text, out.input.source_path);
  SynthesisOptions so = options.layers.synthesis;
  so.upper_bound = true;
  if (so.progress)
    std::fprintf(stderr, "mlsr tune: the winner's final stopped at its cap of %lld sweeps; %.1f s left: again with up to %lld\n",
                 static_cast<long long>(r.problem.max_iterations), left, static_cast<long long>(cap));
  so.progress = false;
  Synthesis longer = synthesize(written, so);
  out.total_sweeps += longer.dp.sweeps();
  const PolicyTable t = make_policy_table(longer);
  const double before = synthesis_objective(r.synthesis, out.input), after = layer_search::objective_with_values(t, t.value, out.input);
  if (!(after > before)) return;
  if (out.input.initial_state) f.bound_at_initial_state = initial_decision(t, *out.input.initial_state).lower_bound;
  if (std::any_of(t.inside.begin(), t.inside.end(), [](auto in) { return static_cast<bool>(in); }))
    f.mean_bound = layer_search::mean_inside_bound(t);
  f.objective = after;
  f.iterations = longer.dp.iterations;
  f.converged = longer.dp.converged;
  f.sweeps += longer.dp.sweeps();
  f.max_iterations = cap;
  f.failure = "DP continued with the time left: " + std::to_string(longer.dp.iterations) + " sweeps" +
              (longer.dp.converged ? ", converged" : " (capped, a valid, lower bound)");
  r.total_sweeps += longer.dp.sweeps();
  r.problem = written;
  r.synthesis = std::move(longer);
  out.variants[static_cast<size_t>(out.winner)].objective = f.objective;
}

}  // namespace

VariantSearchResult search_variants(const Problem& problem, const VariantSearchOptions& options) {
  const auto start = Clock::now();
  double budget = options.budget_seconds > 0.0 ? options.budget_seconds
                  : problem.layers_auto        ? problem.layers_auto->budget_seconds
                                               : 0.0;
  if (!(budget > 0.0) || !std::isfinite(budget))
    throw Error(problem.source_path + ": the tuning budget is " + layer_search::format(budget) +
                " s; expected a number of seconds > 0 (--budget SECONDS, or layers_auto.budget_seconds)");
  VariantSearchResult out;
  out.budget_seconds = budget;
  out.variants = problem_variants(problem);
  std::vector<Screened> screened;
  const int steps = layer_search::score_steps(problem);
  resolve_automatic_method(problem, out.variants, options.layers);
  for (TriedVariant& v : out.variants) {
    screened.push_back(screen_variant(problem, v, options.layers));
    v.score = variant_score(problem, v, screened.back(), steps);
    if (options.layers.synthesis.progress)
      std::fprintf(stderr, "mlsr tune: screened variant %zu (%s): score %.4g, %s, %.1f s\n", screened.size() - 1,
                   describe(v).c_str(), v.score, v.status.c_str(), v.seconds);
  }
  if (options.screen) screen_out_dominated(out.variants, screened);
  for (size_t i = 0; i < screened.size(); ++i)
    if (out.variants[i].status != "not run") screened[i].search.reset();
  // The most promising first (score, ties: the listed order, the file's own first): each gets
  // half of the budget left (the last all of it), enough for full DPs where one fits, and what
  // a variant leaves unused (early stop, a converged search) goes to the later ones.
  std::vector<size_t> to_run;
  for (size_t i = 0; i < out.variants.size(); ++i)
    if (out.variants[i].status == "not run") to_run.push_back(i);
  std::stable_sort(to_run.begin(), to_run.end(),
                   [&](size_t a, size_t b) { return out.variants[a].score > out.variants[b].score; });
  for (size_t k = 0; k < to_run.size(); ++k) {
    TriedVariant& v = out.variants[to_run[k]];
    v.order = static_cast<int>(k);
    const double left = budget - seconds_since(start);
    const double share = k + 1 == to_run.size() ? left : std::max(left / static_cast<double>(to_run.size() - k), first_share * left);
    if (!(share > 0.0)) {
      v.reason = "the budget was spent before it";
      continue;
    }
    if (options.layers.synthesis.progress)
      std::fprintf(stderr, "mlsr tune: variant %zu (%s): %.1f s\n", to_run[k], describe(v).c_str(), share);
    if (run_variant(problem, v, screened[to_run[k]], share, options, out)) out.winner = static_cast<int>(to_run[k]);
  }
  out.seconds = seconds_since(start);
  if (out.winner < 0) {
    std::ostringstream m;
    m << problem.source_path << ": mlsr tune found no feasible variant within " << layer_search::format(budget) << " s:";
    for (const TriedVariant& v : out.variants) m << "\n  " << describe(v) << ": " << v.status << (v.reason.empty() ? "" : ": " + v.reason);
    throw Error(m.str());
  }
  out.variants[static_cast<size_t>(out.winner)].status = "winner";
  top_up_winner(out, budget - seconds_since(start), options);
  out.seconds = seconds_since(start);
  return out;
}

}  // namespace mlsr
