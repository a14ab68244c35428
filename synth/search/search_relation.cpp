// The layer search's first stage: the abstraction prepared once, the relation every candidate
// uses (D, a box's w, or the optimised ellipsoid's K and D, fixed once) and the ε range
// [ε_low, ε_high] the candidates are drawn from. See search_state.hpp.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "common/core/error.hpp"
#include "synth/relation/similarity_box.hpp"
#include "synth/relation/similarity_check.hpp"
#include "synth/search/search_state.hpp"
#include "synth/search/search_text.hpp"

namespace mlsr::layer_search {

void Search::prepare() {
  // ε_high: the largest half of a region's smallest side (output space). A
  // larger ε cannot place a relation ball inside any region.
  double high = 0.0;
  for (const Region& r : problem_.regions) high = std::max(high, 0.5 * (r.box.upper - r.box.lower).minCoeff());
  if (!(high > 0.0)) high = 0.5 * (problem_.state_space.upper - problem_.state_space.lower).minCoeff();
  // The abstraction method is chosen (and its memory checked) for the largest layer count tried.
  Problem sized = problem_;
  const bool reduced = problem_.reduction.has_value();
  double top = 1.0;
  if (reduced) {
    // One quantification of R_r serves every candidate (docs/reduction.md): its box of x_r
    // covers grid layers up to cover_epsilon (the problem's, or ε_high), with the D of a
    // layer-1 self-pair at that ε (or the given D) — the D every candidate then uses.
    top = problem_.reduction->cover_epsilon.value_or(high);
    sized.reduction->cover_epsilon = top;
  }
  sized.layers.assign(static_cast<size_t>(max_layers_), LayerSpec{});
  for (int i = 0; i < max_layers_; ++i) sized.layers[static_cast<size_t>(i)].epsilon = top / (i + 1);
  prepare_base(sized);
  if (reduced && !box_shape() && problem_.interface.feedback == FeedbackMode::optimised) {
    // The optimised ellipsoid: K and D fixed once on the reduced grid (fix_optimised_gain), then
    // the synthesis prepared again with them given, so that R_r's cover is sized with that D.
    fix_optimised_gain(std::min(top, high));
    sized.interface.feedback = FeedbackMode::given;
    sized.interface.K = result_.K;
    sized.D = base_.model.frame * set_.D * base_.model.frame.transpose();
    prepare_base(sized);
  }
  const Eigen::MatrixXd vertices = deviation_vertices(system_.cell_widths);
  auto deviation_norm = [&](const Eigen::MatrixXd& D) {
    double m = 0.0;
    for (Eigen::Index v = 0; v < vertices.cols(); ++v)
      m = std::max(m, std::sqrt(vertices.col(v).dot(D * vertices.col(v))));
    return m;
  };
  if (reduced) {
    set_ = base_.similarity.set;
    result_.D_computed = !problem_.D && !box_shape();
    // The composed precision ε_r + ε_i must fit in a region, and ε_1 ≤ cover_epsilon.
    epsilon_reduction_ = base_.reduction->relation.epsilon;
    high = std::min(top, composed_high(high));
    if (options_.synthesis.progress)
      std::fprintf(stderr, "mlsr tune: reduction quantified once for grid layers up to ε = %.4g: ε_r = %.6g, δ_r = %.3g\n",
                   top, epsilon_reduction_, base_.reduction->relation.delta);
  } else {
    fix_relation(high);
    high = std::min(high, std::max(state_space_high(), excursion_high()));
  }
  // ε_low: just above the deviation set's D-radius, or for a box the largest ratio g_k / (2 w_k)
  // (below it no relation is invariant).
  const double low = box_shape() ? 1.02 * (system_.cell_widths.array() / (2.0 * set_.box.array())).maxCoeff()
                                 : 1.02 * deviation_norm(set_.D);
  if (reduced && !(high > low)) {
    result_.epsilon_low = low;
    result_.epsilon_high = high;
    std::ostringstream m;
    m << problem_.source_path << ": [layers_auto] has no ε range: the smallest invariant grid layer needs ε > "
      << format(low) << " but the regions leave at most " << format(high)
      << (reduced ? " after the reduction's ε_r = " + format(epsilon_reduction_) : std::string())
      << "; expected a finer grid (smaller cells) or larger regions"
      << (reduced ? ", or a reduction with a smaller ε_r (reduction.cover_epsilon, truncation, projection)" : "");
    throw Error(m.str());
  }
  result_.epsilon_low = std::min(low, high);
  result_.epsilon_high = high;
  if (box_shape()) {
    fix_box();
  } else {
    result_.D = base_.model.frame * set_.D * base_.model.frame.transpose();
    base_.problem.D = result_.D;
    base_.grid_problem.D = result_.D;
    system_.D = set_.D;
  }
  if (options_.synthesis.progress)
    std::fprintf(stderr, "mlsr tune: prepared the abstraction (%s) in %.2f s; ε range [%.4g, %.4g]\n",
                 abstraction_method_name(base_.choice.method), elapsed(), result_.epsilon_low,
                 result_.epsilon_high);
  if (elapsed() > budget_)
    throw Error(problem_.source_path + ": key 'layers_auto.budget_seconds': " + format(budget_) +
                " s is too small: preparing the abstraction alone took " + format(elapsed()) +
                " s; expected a budget of at least a few times that");
}

// base_: the synthesis prepared for `sized` (abstraction, R_r), its layers cleared; system_ its
// grid relation's input.
void Search::prepare_base(const Problem& sized) {
  base_ = prepare_synthesis(sized, options_.synthesis);
  for (Problem* p : {&base_.problem, &base_.grid_problem}) {
    p->layers.clear();
    p->layers_auto.reset();
    p->abstraction_method = base_.choice.method;
  }
  system_ = similarity_input(base_.grid_problem, base_.model, base_.grid, base_.choice.method);
}

// The relation every candidate uses, without a reduction: a box's w (box_widths: the given
// box, or the default one, which does not depend on ε; of the closed loop with a given K, as
// quantify_with_interface), or D (the problem's, or SPEC §5's from layer 1's self-pair at the
// coarse end of the range; of the closed loop with a given K). ε_high for a box: the output box
// ε (|C| w)_k must fit a region on every output axis.
void Search::fix_relation(double& high) {
  SimilarityInput relation = system_;
  if (relation.feedback == FeedbackMode::given) relation.A = system_.A + system_.B * system_.K;
  relation.feedback = FeedbackMode::none;
  if (box_shape()) {
    set_ = ErrorSet::box_set(box_widths(relation));
    high = composed_high(high);
  } else if (problem_.interface.feedback == FeedbackMode::optimised) {
    fix_optimised_gain(high);
  } else if (problem_.D) {
    set_ = ErrorSet::ellipsoid(base_.model.frame.transpose() * *problem_.D * base_.model.frame);
  } else {
    try {
      set_ = ErrorSet::ellipsoid(compute_weighting_matrix(relation, high));
    } catch (const Error& e) {
      if (e.kind() != ErrorKind::bad_input) throw;
      set_ = ErrorSet::ellipsoid(compute_weighting_matrix(relation, 2.0 * high));
    }
    result_.D_computed = true;
  }
}

// feedback "optimised" with the ellipsoid: K and D come from layer 1's ε (the invariant ellipsoid
// scaled to it, similarity_interface.hpp), so they are computed once and every candidate uses
// them as a given K with a given D; the tuned problem states feedback = "given", K and D (which
// reproduce that relation; "optimised" would recompute K and D from its ε_1). They are computed
// at an ε below the invariant ellipsoid's output radius ρ* (half the deviation set's largest
// output, ≤ ρ*): there D is scaled to C'C ⪯ D tightly, D = ρ*² X⁻¹, the same for every ε ≤ ρ*,
// so ρ* S is the invariant ellipsoid; finer layers are coupled (δ > 0), coarser ones exceed the
// margin (δ = 1).
void Search::fix_optimised_gain(double high) {
  const Eigen::MatrixXd vertices = deviation_vertices(system_.cell_widths);
  const double probe = 0.5 * (system_.C * vertices).colwise().norm().maxCoeff();
  SimilarityInput at_probe = system_;
  at_probe.epsilon = {probe > 0.0 ? std::min(probe, high) : high};
  adopt_fixed_gain(quantify_layers(at_probe), at_probe.epsilon.front());
}

// Every candidate then uses s's layer-1 gain as a given K with s's D.
void Search::adopt_fixed_gain(const LayerSimilarity& s, double at_epsilon) {
  if (s.K.empty() || s.K[0].empty() || s.K[0][0].size() == 0 || s.set.D.size() == 0)
    throw Error(problem_.source_path + ": key 'interface.feedback': \"optimised\" with the ellipsoid found no gain at "
                "ε = " + format(at_epsilon) + " (layer 1's self-pair); expected a larger interface.margin, "
                "feedback = \"given\" with K, or [similarity] shape = \"box\"");
  set_ = s.set;
  system_.feedback = FeedbackMode::given;
  system_.K = s.K[0][0];
  const Eigen::MatrixXd K_state = system_.K * base_.model.frame.transpose();
  for (Problem* p : {&base_.problem, &base_.grid_problem}) {
    p->interface.feedback = FeedbackMode::given;
    p->interface.K = K_state;
  }
  result_.D_computed = true;
  result_.gain_fixed = true;
  result_.K = K_state;
  if (options_.synthesis.progress)
    std::fprintf(stderr, "mlsr tune: interface gain and D fixed once at ε = %.4g (feedback \"optimised\", ellipsoid)\n",
                 at_epsilon);
}

// A box's w is the same for every candidate; a computed one is written into the tuned problem
// (similarity.box, state frame = grid frame only, and not with a reduction, whose x_r box the
// parser cannot check against C_r: otherwise it is recomputed, the same way).
void Search::fix_box() {
  result_.box = set_.box;
  if (!problem_.similarity_box && !problem_.reduction && base_.model.frame.isIdentity(0.0)) {
    result_.box_computed = true;
    base_.problem.similarity_box = set_.box;
    base_.grid_problem.similarity_box = set_.box;
  }
}

// The largest ε whose output set still fits in the image of X — per output axis half the extent
// of C X (0.5 Σ_l |C_kl| (upper_l − lower_l)) over the output radius per unit ε, the smallest axis.
// Measured on integrator_chain_3 --budget 300 (one candidate per variant fits): half the
// extent 0.9433 (ε = 0.7), the whole extent 0.8699 (ε = 0.62 after starting at 1.4). The
// hand-found ε = 0.8 (0.9942) lies above half; reaching it needs more candidates per variant. Regions far larger than X (a safe set of ±10 around X = ±0.7)
// would otherwise make ε_high, and the search's coarsest candidates, meaningless and slow.
double Search::state_space_high() const {
  const Eigen::VectorXd extent =
      0.5 * problem_.model.C.cwiseAbs() * (problem_.state_space.upper - problem_.state_space.lower);
  double smallest = std::numeric_limits<double>::infinity();
  for (Eigen::Index k = 0; k < extent.size(); ++k) smallest = std::min(smallest, extent(k) / label_radius(k));
  return smallest;
}

// The optimised ellipsoid's fixed K and D (fix_optimised_gain): the largest ε whose excursion
// max_{e ∈ ε S} |(K e)_a| = ε √(k_a D⁻¹ k_aᵀ) stays within margin_a on every input axis (0 for
// other relations). The invariant ellipsoid ρ* S lies below it (it keeps the margin), and there
// δ ≈ 0: on integrator_chain_3 (X = ±0.7, ρ* ≈ 0.76) the image of X alone (state_space_high)
// cut the range at 0.7, where δ > 0 (0.9433 at x0 against 0.9942 at ε = 0.8).
double Search::excursion_high() const {
  if (box_shape() || problem_.interface.feedback != FeedbackMode::optimised || system_.K.size() == 0 ||
      set_.D.size() == 0 || system_.margin.size() != system_.K.rows())
    return 0.0;
  const Eigen::MatrixXd spread = system_.K * set_.D.inverse() * system_.K.transpose();
  double high = std::numeric_limits<double>::infinity();
  for (Eigen::Index a = 0; a < spread.rows(); ++a)
    if (spread(a, a) > 0.0) high = std::min(high, system_.margin(a) / std::sqrt(spread(a, a)));
  return std::isfinite(high) ? high * (1.0 - 1e-9) : 0.0;
}

// The grid layer's output set C(ε S) on output `axis` per unit ε: 1 for an ellipsoid (a ball),
// (|C| w)_axis for a box.
double Search::label_radius(Eigen::Index axis) const {
  return box_shape() ? (base_.model.C.cwiseAbs() * set_.box)(axis) : 1.0;
}

// R_r's part of the composed output set on output `axis` (composed_output_set, SPEC §12/§15):
// ε_r for an ellipsoid (a ball), ε_r Σ_l |C_kl| w_l for a box; 0 without a reduction.
double Search::reduction_radius(Eigen::Index axis) const {
  if (!base_.reduction || base_.reduction->relation.set.shape != RelationShape::box) return epsilon_reduction_;
  const ReducedRelation& rel = base_.reduction->relation;
  return output_set(rel.set, base_.reduction->model.C, rel.epsilon).radii(axis);
}

// ε_high with R_r: the largest grid-layer ε whose composed output set fits in a region — per
// output axis half the region's side less R_r's radius there, the smallest axis, the best region
// (`high` − ε_r for an ellipsoid R_r, whose radius is the same on every axis).
// A box grid layer divides each axis by its radius per unit ε (label_radius).
double Search::composed_high(double high) const {
  const bool box_reduction = base_.reduction && base_.reduction->relation.set.shape == RelationShape::box;
  if ((!box_reduction && !box_shape()) || problem_.regions.empty()) return high - epsilon_reduction_;
  double best = -std::numeric_limits<double>::infinity();
  for (const Region& r : problem_.regions) {
    double smallest = std::numeric_limits<double>::infinity();
    for (Eigen::Index k = 0; k < r.box.lower.size(); ++k)
      smallest = std::min(smallest, (0.5 * (r.box.upper(k) - r.box.lower(k)) - reduction_radius(k)) / label_radius(k));
    best = std::max(best, smallest);
  }
  return best;
}

}  // namespace mlsr::layer_search
