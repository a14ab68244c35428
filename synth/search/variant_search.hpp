// The outer search of `mlsr tune` (SPEC §13, docs/tuning.md, issue #35): on any problem file,
// the relation's shape × the interface × the abstraction mode, each with the layer search
// (layer_search.hpp) on it, and the best of them.
//
// Input: a problem, with [layers_auto] or with explicit [[layers]] (then a [layers_auto] is
// derived: count 2, the objective at synthesis.initial_state, or the mean without one).
// Variants: shape ∈ {ellipsoid, box}; interface ∈ {none, optimised with a margin of 10 % or
// 90 % of each input axis's half range} (a "given" K of the file is kept as a further one; an
// interface needs inputs with a range); abstraction.method ∈ {the file's, snapped} when the
// model splits into ≥ 2 blocks (their deviation sets differ: ±g/2 against ±g; the file's auto is
// named block where auto, sized for the search, would fall back to snapped), else the file's.
// Each variant is the problem's own TOML with those keys set, so its tuned problem
// (tuned_problem.hpp) names them and `mlsr synth` reproduces the winner bit for bit.
// Cost: every variant is screened first (prepare and the ε–δ curve, no DP): a variant whose
// curve has no feasible point is dropped ("infeasible"), and one whose every curve point
// (output radius of the labels per axis, self-pair δ) is matched or beaten by another
// variant with the same interface and mode (the same Û and abstraction kernel: for one layer
// its DP can only do better) is "screened out". The rest run; every candidate DP may stop
// early once its certified upper bound is below the best bound found (early_stop.cpp), and a variant whose every single layer was
// stopped so is abandoned. The variants run in the order of a cheap score of their curve
// (relation_choice.hpp's (1 − δ)^T κ), each with half of the budget left (the last: all).
// Guarantee: the winner is a real layer search's winner (its bound a valid lower bound,
// layer_search.hpp); every variant tried is reported with its cost, its bound or why not.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/spec/problem.hpp"
#include "synth/search/layer_search.hpp"

namespace mlsr {

struct VariantSearchOptions {
  LayerSearchOptions layers;   // each variant's layer search (budget and stop_below set per variant)
  double budget_seconds = 0.0;  // > 0: overrides layers_auto.budget_seconds (the whole search's)
  bool screen = true;           // drop dominated variants before their DPs
  bool early_stop = true;       // stop candidates' DPs on their certified upper bound
};

struct TriedVariant {
  std::string shape, feedback, method;  // "ellipsoid"/"box", "none"/"optimised"/"given", the method ("" = the file's)
  double margin = 0.0;                  // the margin fraction of the half input range (optimised)
  std::string status;                   // "winner", "evaluated", "infeasible", "screened out", "abandoned", "not run"
  std::string reason;                   // why not evaluated (or the layer search's error)
  double objective = 0.0;               // the variant's final objective (NaN when none)
  double seconds = 0.0, budget_seconds = 0.0;
  std::int64_t sweeps = 0;              // all DP sweeps of its layer search
  std::size_t configurations = 0;
  int stopped_early = 0;                // its candidates dropped by their upper bound
  std::vector<SweepPoint> curve;        // its screen: the ε–δ curve
  int order = -1;                       // its place in the run order (0: first), −1 when not run
  double score = 0.0;                   // the screen's score (max over the curve of (1 − δ)^T κ(ε)): the order run
};

struct VariantSearchResult {
  LayerSearchResult best;  // the winning variant's layer search (its problem is written)
  Problem input;           // the winning variant's problem (what tuned_problem_text started from)
  std::vector<TriedVariant> variants;
  int winner = -1;
  double seconds = 0.0, budget_seconds = 0.0;
  std::int64_t total_sweeps = 0;
  double best_single = 0.0;  // the best full single layer of the variants run so far
};

// The variants of a problem (status "not run"), in the order they are tried: the file's own first.
std::vector<TriedVariant> problem_variants(const Problem& problem);
// The problem of a variant: its TOML with shape, interface, method and a [layers_auto]
// (derived when the file lists layers) of `budget` seconds.
Problem variant_problem(const Problem& problem, const TriedVariant& v, double budget);

// Throws Error (bad_input) for a budget ≤ 0 or not finite, and when no variant is feasible
// (naming each one's reason).
VariantSearchResult search_variants(const Problem& problem, const VariantSearchOptions& options = {});

}  // namespace mlsr
