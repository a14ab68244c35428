// The multi-layered robust DP (SPEC §6) against independent truth: a dense
// product-MDP solver, Monte-Carlo runs of the abstract model under the stored
// policy, monotonicity in δ and ε, and the paper's claims on the car park.
#include <omp.h>

#include <algorithm>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "common/abstraction/abstraction.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/core/rounding_slack.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "support/test_support.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

// A small random problem: 1-D or 2-D, a handful of cells and inputs.
std::string random_problem_text(std::mt19937_64& rng, int dim, const std::string& formula, int layers = 1,
                                bool fixed_switching = false) {
  std::uniform_real_distribution<double> a(-0.6, 0.9), b(0.3, 1.0), sigma(0.3, 1.2);
  std::uniform_int_distribution<int> cells(4, dim == 1 ? 12 : 6);
  std::ostringstream s;
  auto row = [&](auto gen) {
    std::ostringstream r;
    r << "[";
    for (int i = 0; i < dim; ++i) r << (i ? ", " : "") << gen(i);
    r << "]";
    return r.str();
  };
  s << "[model]\nA = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? a(rng) : 0.1 * a(rng); });
  s << "]\nB = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? b(rng) : 0.0; });
  s << "]\nC = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? 1.0 : 0.0; });
  s << "]\nBw = [";
  for (int i = 0; i < dim; ++i) s << (i ? ", " : "") << row([&](int j) { return i == j ? sigma(rng) : 0.0; });
  s << "]\n[state_space]\nlower = " << row([](int) { return -4.0; }) << "\nupper = " << row([](int) { return 4.0; })
    << "\ncells = " << row([&](int) { return cells(rng); }) << "\n";
  s << "[inputs]\nlower = " << row([](int) { return -1.0; }) << "\nupper = " << row([](int) { return 1.0; })
    << "\npoints = " << row([](int) { return 3; }) << "\n";
  s << "[abstraction]\ntolerance = 1e-12\n";
  s << "[spec]\nformula = \"" << formula << "\"\n";
  s << "[spec.regions.p1]\nlower = " << row([](int) { return 1.0; }) << "\nupper = " << row([](int) { return 3.0; }) << "\n";
  s << "[spec.regions.p2]\nlower = " << row([](int d) { return d == 0 ? -3.0 : -4.0; }) << "\nupper = " << row([](int d) { return d == 0 ? -1.0 : 4.0; }) << "\n";
  s << "[spec.regions.p3]\nlower = " << row([](int) { return -1.0; }) << "\nupper = " << row([](int) { return 0.5; }) << "\n";
  for (int i = 0; i < layers; ++i) s << "[[layers]]\nepsilon = " << 0.4 / (i + 1) << "\n";
  if (fixed_switching) {
    // Layer i → i + 1 on the left half, stay on the right half; the last layer stays.
    s << "[switching]\nmode = \"fixed\"\n";
    for (int i = 1; i <= layers; ++i) {
      if (i < layers)
        s << "[[switching.rules]]\nfrom = " << i << "\nto = " << i + 1 << "\nregion = { lower = "
          << row([](int) { return -4.0; }) << ", upper = " << row([](int d) { return d == 0 ? 0.0 : 4.0; }) << " }\n";
      s << "[[switching.rules]]\nfrom = " << i << "\nto = " << i << "\n";
    }
  }
  s << "[synthesis]\ntolerance = 1e-12\nmax_iterations = 100000\n";
  return s.str();
}

struct Pieces {
  Problem problem;
  LinearModel model;
  Grid grid;
  Abstraction abs;
  Dfa dfa;
  LayerStructure layers;
};

Pieces pieces_of(const std::string& text) {
  Pieces p;
  p.problem = parse_problem(text);
  p.model = make_linear_model(p.problem.model);
  p.grid = make_grid(p.problem, p.model);
  p.abs = build_abstraction(p.model, p.grid, make_input_points(p.problem.input_space, p.problem.input_points),
                            p.problem.truncation_tolerance, std::int64_t{1} << 32);
  p.dfa = problem_dfa(p.problem);
  p.layers = make_layer_structure(p.problem, p.model, p.grid, p.dfa);
  return p;
}

std::vector<EpsilonSuccessors> successors_for(const Pieces& p, const std::vector<double>& radii) {
  const Eigen::MatrixXd outputs = p.grid.centers() * p.model.C.transpose();
  std::vector<EpsilonSuccessors> s;
  for (double r : radii) s.push_back(epsilon_successors(p.dfa, outputs, r, p.problem.regions));
  return s;
}

RobustDpSettings tight() {
  RobustDpSettings s;
  s.tolerance = 1e-13;
  s.max_iterations = 200000;
  return s;
}

// Optimal reachability of the product MDP (cell, q) by dense value iteration,
// written independently of robust_dp: dense matrices, no layers, no ε.
std::vector<double> dense_optimal_reachability(const Pieces& p) {
  const std::int64_t N = p.grid.num_cells;
  const int Q = p.dfa.num_states;
  std::vector<Eigen::MatrixXd> P;
  for (const auto& t : p.abs.transitions) P.emplace_back(Eigen::MatrixXd(t));
  std::vector<int> letter(static_cast<size_t>(N));
  for (std::int64_t c = 0; c < N; ++c) letter[static_cast<size_t>(c)] = static_cast<int>(letter_at(p.model.C * p.grid.center(c), p.problem.regions));
  std::vector<double> V(static_cast<size_t>(N * Q), 0.0), next = V;
  for (int it = 0; it < 200000; ++it) {
    double change = 0;
    for (std::int64_t c = 0; c < N; ++c)
      for (int q = 0; q < Q; ++q) {
        if (!p.dfa.is_active(q)) continue;
        double best = 0;
        for (const auto& Pu : P) {
          double sum = 0;
          for (std::int64_t d = 0; d < N; ++d) {
            const int q2 = p.dfa.next(q, static_cast<std::uint32_t>(letter[static_cast<size_t>(d)]));
            const double v = p.dfa.accepting[static_cast<size_t>(q2)] ? 1.0 : V[static_cast<size_t>(d * Q + q2)];
            sum += Pu(c, d) * v;
          }
          best = std::max(best, sum);
        }
        next[static_cast<size_t>(c * Q + q)] = best;
        change = std::max(change, std::abs(best - V[static_cast<size_t>(c * Q + q)]));
      }
    std::swap(V, next);
    if (change < 1e-14) break;
  }
  return V;
}

const char* formulas[] = {"!p2 U p1", "F p1", "F(p1 & F p3)", "(p3 | !p2) U (p1 & X p1)", "!p2 U (p3 & (!p2 U p1))"};

TEST(RobustDp, ExactLayerEqualsDenseOptimalReachability) {
  std::mt19937_64 rng(20261214);
  for (int trial = 0; trial < 10; ++trial) {
    const int dim = 1 + trial % 2;
    const Pieces p = pieces_of(random_problem_text(rng, dim, formulas[trial % 5]));
    const Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(1, 1);
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.0}), zero, p.layers, tight());
    ASSERT_TRUE(r.converged);
    ASSERT_TRUE(r.evaluation_converged);
    const std::vector<double> dense = dense_optimal_reachability(p);
    double worst = 0;
    for (std::int64_t c = 0; c < p.grid.num_cells; ++c)
      for (int q = 0; q < p.dfa.num_states; ++q) {
        if (!p.dfa.is_active(q)) continue;
        const double v = r.value[static_cast<size_t>(r.index(0, q, c))];
        const double d = dense[static_cast<size_t>(c * p.dfa.num_states + q)];
        // Conservative: never above the exact optimum (beyond convergence noise).
        EXPECT_LE(v, d + 1e-10) << "trial " << trial << " cell " << c << " q " << q;
        worst = std::max(worst, std::abs(v - d));
      }
    EXPECT_LT(worst, 1e-8) << "trial " << trial << " formula " << formulas[trial % 5];
  }
}

// The stored policy, simulated on the abstract product chain, reaches
// acceptance with the frequency the DP claims (ε = 0, δ = 0).
TEST(RobustDp, ValueMatchesMonteCarloOfStoredPolicy) {
  std::mt19937_64 rng(7);
  const Pieces p = pieces_of(random_problem_text(rng, 2, "!p2 U (p3 & (!p2 U p1))"));
  const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.0}), Eigen::MatrixXd::Zero(1, 1), p.layers, tight());
  const std::int64_t N = p.grid.num_cells;
  std::vector<int> letter(static_cast<size_t>(N));
  for (std::int64_t c = 0; c < N; ++c) letter[static_cast<size_t>(c)] = static_cast<int>(letter_at(p.model.C * p.grid.center(c), p.problem.regions));
  std::mt19937_64 sim(99);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  int checked = 0;
  for (std::int64_t start = 0; start < N; start += 3) {
    const int q0 = p.dfa.next(p.dfa.initial, static_cast<std::uint32_t>(letter[static_cast<size_t>(start)]));
    if (!p.dfa.is_active(q0)) continue;
    const double value = r.value[static_cast<size_t>(r.index(0, q0, start))];
    const int n = 4000;
    int hits = 0;
    for (int k = 0; k < n; ++k) {
      std::int64_t cell = start;
      int q = q0;
      for (int t = 0; t < 2000 && p.dfa.is_active(q); ++t) {
        const int u = r.input[static_cast<size_t>(r.index(0, q, cell))];
        const TransitionMatrix& P = p.abs.transitions[static_cast<size_t>(u)];
        double x = uniform(sim);
        std::int64_t next = -1;
        for (TransitionMatrix::InnerIterator it(P, cell); it; ++it) {
          x -= it.value();
          if (x < 0) {
            next = it.col();
            break;
          }
        }
        if (next < 0) {
          q = -1;
          break;
        }
        cell = next;
        q = p.dfa.next(q, static_cast<std::uint32_t>(letter[static_cast<size_t>(cell)]));
      }
      hits += q >= 0 && p.dfa.accepting[static_cast<size_t>(q)];
    }
    const double f = static_cast<double>(hits) / n;
    const double half_width = 3.29 * std::sqrt(std::max(value * (1 - value), 1e-4) / n) + 1e-3;  // 99.9 %
    EXPECT_NEAR(f, value, half_width) << "start cell " << start;
    ++checked;
  }
  EXPECT_GT(checked, 3);
}

TEST(RobustDp, RobustNeverAboveNominalAndMonotoneInDeltaAndEpsilon) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 4; ++trial) {
    const Pieces p = pieces_of(random_problem_text(rng, 1 + trial % 2, formulas[(trial + 1) % 5], 2));
    auto run = [&](double eps1, double eps2, const Eigen::MatrixXd& delta) {
      RobustDpSettings s = tight();
      s.tolerance = 1e-11;
      return robust_dynamic_program(p.abs, p.dfa, successors_for(p, {eps1, eps2}), delta, p.layers, s).value;
    };
    const Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(2, 2);
    Eigen::MatrixXd d1(2, 2), d2(2, 2);
    d1 << 0.0, 0.05, 0.0, 0.02;
    d2 << 0.01, 0.08, 0.0, 0.03;  // every entry ≥ d1
    const auto nominal = run(0.0, 0.0, zero);
    const auto robust1 = run(0.4, 0.2, d1);
    const auto robust2 = run(0.4, 0.2, d2);
    const auto wider = run(0.6, 0.3, d1);
    // Monotone at the fixed points; the iterates stop within ~1e-9 of them.
    for (size_t k = 0; k < nominal.size(); ++k) {
      EXPECT_LE(robust1[k], nominal[k] + 1e-9) << k;
      EXPECT_LE(robust2[k], robust1[k] + 1e-9) << k;
      EXPECT_LE(wider[k], robust1[k] + 1e-9) << k;
    }
  }
}

TEST(RobustDp, IdenticalWithOneAndTwoThreads) {
  std::mt19937_64 rng(5);
  const Pieces p = pieces_of(random_problem_text(rng, 2, "F(p1 & F p3)", 2));
  Eigen::MatrixXd delta(2, 2);
  delta << 0.0, 0.1, 0.0, 0.01;
  RobustDpSettings parallel = tight();
  parallel.min_parallel_cells = 0;  // exercise the threaded path on a small grid
  parallel.adaptive_threads = false;  // really 2 threads in every sweep
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto one = robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.4, 0.2}), delta, p.layers, parallel);
  omp_set_num_threads(2);
  const auto two = robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.4, 0.2}), delta, p.layers, parallel);
  omp_set_num_threads(saved);
  EXPECT_EQ(one.value, two.value);
  EXPECT_EQ(one.input, two.input);
  EXPECT_EQ(one.next_layer, two.next_layer);
  EXPECT_EQ(one.iterations, two.iterations);
}

TEST(RobustDp, IterationCapIsReportedAndStillALowerBound) {
  std::mt19937_64 rng(3);
  const Pieces p = pieces_of(random_problem_text(rng, 1, "!p2 U p1"));
  RobustDpSettings capped = tight();
  capped.max_iterations = 3;
  const auto few = robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.0}), Eigen::MatrixXd::Zero(1, 1), p.layers, capped);
  const auto full = robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.0}), Eigen::MatrixXd::Zero(1, 1), p.layers, tight());
  EXPECT_FALSE(few.converged);
  EXPECT_EQ(few.iterations, 3);
  for (size_t k = 0; k < few.value.size(); ++k) EXPECT_LE(few.value[k], full.value[k] + 1e-12);
}

// ---- The certified solver (docs/solver.md) ---------------------------------

// The old solver: plain Jacobi value iteration, then the evaluation of the
// extracted policy from V ≡ 0, both run to 1e-13.
RobustDpSettings old_jacobi() {
  RobustDpSettings s = tight();
  s.extrapolate = false;
  s.force_policy_evaluation = true;
  return s;
}

Eigen::MatrixXd random_delta(std::mt19937_64& rng, int L) {
  std::uniform_real_distribution<double> d(0.0, 0.04);
  Eigen::MatrixXd delta(L, L);
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j) delta(i, j) = (i + j) % 3 == 0 ? 0.0 : d(rng);  // some exact zeros
  return delta;
}

std::vector<double> radii_for(int L) {
  std::vector<double> r;
  for (int i = 0; i < L; ++i) r.push_back(0.4 / (i + 1));
  return r;
}

// Independent evaluation of a stored policy on the exact abstraction: plain loops over
// the sparse rows, the paper's operator with cost δ_ij alone (no slack, no floor), run
// from V ≡ 0 to 1e-14. Its limit is the stored policy's robust value on M̂.
std::vector<double> evaluate_stored_policy(const Pieces& p, const std::vector<EpsilonSuccessors>& succ,
                                           const Eigen::MatrixXd& delta, const RobustDpResult& r) {
  const int L = r.num_layers, Q = r.num_states;
  const std::int64_t N = r.num_cells;
  std::vector<double> V(r.value.size(), 0.0), next = V;
  for (size_t k = 0; k < V.size(); ++k)
    if (r.input[k] < 0) V[k] = next[k] = r.value[k];  // accepting 1, absent 0
  auto v_at = [&](std::int64_t cell, int q, int j) {
    if (p.dfa.accepting[static_cast<size_t>(q)]) return 1.0;
    if (p.dfa.sink[static_cast<size_t>(q)]) return 0.0;
    double best = 0.0;
    for (int k = 0; k <= j; ++k)
      if (p.layers.present(k, cell, q)) best = std::max(best, V[static_cast<size_t>(r.index(k, q, cell))]);
    return best;
  };
  for (int sweep = 0; sweep < 1000000; ++sweep) {
    double change = 0.0;
    for (int i = 0; i < L; ++i)
      for (int q = 0; q < Q; ++q)
        for (std::int64_t c = 0; c < N; ++c) {
          const auto k = static_cast<size_t>(r.index(i, q, c));
          if (r.input[k] < 0) continue;
          const int u = r.input[k], j = r.next_layer[k];
          double sum = 0.0;
          for (TransitionMatrix::InnerIterator it(p.abs.transitions[static_cast<size_t>(u)], c); it; ++it) {
            double worst = 1.0;
            const auto next_states = succ[static_cast<size_t>(j)].at(it.col(), q);
            if (next_states.empty()) worst = 0.0;
            for (std::int32_t q2 : next_states) worst = std::min(worst, v_at(it.col(), q2, j));
            sum += it.value() * worst;
          }
          next[k] = std::clamp(sum - delta(i, j), 0.0, 1.0);
          change = std::max(change, std::abs(next[k] - V[k]));
        }
    std::swap(V, next);
    if (change < 1e-14) break;
  }
  return V;
}

struct SolverCase {
  Pieces pieces;
  std::vector<EpsilonSuccessors> successors;
  Eigen::MatrixXd delta;
};

std::vector<SolverCase> solver_cases() {
  std::mt19937_64 rng(20261215);
  std::vector<SolverCase> cases;
  for (int trial = 0; trial < 12; ++trial) {
    const int L = 2 + trial % 2;
    const bool fixed = (trial / 2) % 2 == 1;
    SolverCase c{pieces_of(random_problem_text(rng, 1 + trial % 2, formulas[trial % 5], L, fixed)), {}, {}};
    c.successors = successors_for(c.pieces, radii_for(L));
    c.delta = random_delta(rng, L);
    cases.push_back(std::move(c));
  }
  return cases;
}

TEST(Solver, NeverAboveTheOldJacobiIterationAndWithinToleranceBelow) {
  int trial = 0;
  std::int64_t old_sweeps = 0, new_sweeps = 0;
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    ASSERT_TRUE(reference.converged && reference.evaluation_converged) << trial;
    for (double tolerance : {1e-6, 1e-9}) {
      RobustDpSettings s;
      s.tolerance = tolerance;
      for (bool gauss_seidel : {false, true}) {
        s.gauss_seidel = gauss_seidel;
        const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
        ASSERT_TRUE(r.converged) << trial;
        EXPECT_TRUE(r.certified) << trial;
        EXPECT_EQ(r.evaluation_iterations, 0) << trial << ": a certified run needs no policy evaluation";
        double above = 0.0, below = 0.0;
        for (size_t k = 0; k < r.value.size(); ++k) {
          above = std::max(above, r.value[k] - reference.value[k]);
          below = std::max(below, reference.value[k] - r.value[k]);
        }
        EXPECT_LE(above, 1e-11) << "trial " << trial << " tolerance " << tolerance << " GS " << gauss_seidel;
        // Stopping at a change < tolerance leaves the values within a few hundred tolerances of the fixed point here.
        EXPECT_LE(below, 300 * tolerance) << "trial " << trial << " tolerance " << tolerance;
        if (tolerance == 1e-6 && !gauss_seidel) new_sweeps += r.sweeps();
      }
    }
    RobustDpSettings old_loose = old_jacobi();
    old_loose.tolerance = 1e-6;
    old_sweeps += robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_loose).sweeps();
    ++trial;
  }
  std::printf("12 random problems, tolerance 1e-6: old Jacobi + evaluation %lld sweeps, certified solver %lld\n",
              static_cast<long long>(old_sweeps), static_cast<long long>(new_sweeps));
  EXPECT_LT(new_sweeps, old_sweeps);
}

// The interval check: the reported upper values are an upper bound of the fixed point of
// the paper's operator (here: at or above a plain Jacobi run of the lower operator to
// 1e-13, and at or above the stored policy's independently evaluated robust value), they
// are not vacuous (the gap is within a few hundred tolerances), and the lower values and
// the policy are those of the run without the check.
TEST(Solver, UpperBoundIsAboveTheFixedPointAndTight) {
  int trial = 0, certified = 0, runs = 0;
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    for (double tolerance : {1e-6, 1e-9}) {
      for (bool gauss_seidel : {false, true}) {
        RobustDpSettings s;
        s.tolerance = tolerance;
        s.gauss_seidel = gauss_seidel;
        const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
        RobustDpSettings without = s;
        without.upper_bound = false;
        const RobustDpResult plain = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, without);
        EXPECT_EQ(r.value, plain.value) << trial;
        EXPECT_EQ(r.input, plain.input) << trial;
        EXPECT_EQ(r.next_layer, plain.next_layer) << trial;
        EXPECT_EQ(plain.upper_iterations, 0);
        EXPECT_EQ(r.sweeps(), plain.sweeps() + r.upper_iterations);
        ++runs;
        if (!r.upper_certified) {
          EXPECT_EQ(r.gap, -1.0);
          EXPECT_TRUE(r.upper_value.empty());
          continue;
        }
        ++certified;
        ASSERT_EQ(r.upper_value.size(), r.value.size());
        EXPECT_LE(r.upper_iterations, s.upper_rounds);
        const std::vector<double> truth = evaluate_stored_policy(p, c.successors, c.delta, r);
        double gap = 0.0;
        for (size_t k = 0; k < r.value.size(); ++k) {
          ASSERT_GE(r.upper_value[k], reference.value[k]) << "trial " << trial << " slot " << k;
          ASSERT_GE(r.upper_value[k], truth[k]) << "trial " << trial << " slot " << k;
          ASSERT_LE(r.upper_value[k], 1.0);
          if (r.input[k] >= 0) gap = std::max(gap, r.upper_value[k] - r.value[k]);
        }
        EXPECT_EQ(gap, r.gap) << trial;
        EXPECT_LE(r.gap, 1000 * tolerance) << "trial " << trial << ": a vacuous upper bound";
      }
    }
    ++trial;
  }
  std::printf("interval check certified in %d of %d runs\n", certified, runs);
  EXPECT_GE(certified, runs * 9 / 10);
}

// Far from the fixed point (a loose tolerance, no extrapolation, one round) the candidate
// is often refused; whatever passes is still at or above the truth.
TEST(Solver, UpperBoundFarFromTheFixedPointIsStillAbove) {
  int refused = 0;
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    RobustDpSettings s;
    s.tolerance = 1e-3;  // stop far from the fixed point
    s.extrapolate = false;
    s.upper_rounds = 1;
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
    if (!r.upper_certified) {
      ++refused;
      continue;
    }
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    for (size_t k = 0; k < r.value.size(); ++k) ASSERT_GE(r.upper_value[k], reference.value[k]) << k;
  }
  std::printf("one-round interval check at tolerance 1e-3 refused in %d of 12 problems\n", refused);
}

// Value iteration cut after two sweeps: the start of the interval check (V plus a margin
// from two change ratios) lies below the fixed point on some problems, and then only the
// check T̂U ≤ U stands between the solver and a reported "upper bound" below the truth. So
// the check must refuse somewhere here, and every bound it passes must be above the truth.
TEST(Solver, UpperBoundFromAStartBelowTheTruthIsRefused) {
  int refused = 0, passed = 0;
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    RobustDpSettings s;
    s.tolerance = 1e-12;
    s.max_iterations = 2;
    s.extrapolate = false;
    s.upper_rounds = 1;
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
    if (!r.upper_certified) {
      ++refused;
      continue;
    }
    ++passed;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    for (size_t k = 0; k < r.value.size(); ++k) ASSERT_GE(r.upper_value[k], reference.value[k]) << k;
  }
  EXPECT_GT(refused, 0) << "no start below the truth: this test would not see a missing check";
  std::printf("interval check after two sweeps: %d refused, %d passed (above the truth)\n", refused, passed);
}

TEST(Solver, StoredPolicyHasTheReportedValue) {
  int trial = 0;
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    RobustDpSettings s;
    s.tolerance = 1e-10;
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
    ASSERT_TRUE(r.certified);
    const std::vector<double> truth = evaluate_stored_policy(p, c.successors, c.delta, r);
    double above = 0.0, below = 0.0;
    for (size_t k = 0; k < r.value.size(); ++k) {
      above = std::max(above, r.value[k] - truth[k]);
      below = std::max(below, truth[k] - r.value[k]);
    }
    EXPECT_LE(above, 1e-12) << "trial " << trial << ": reported above the stored policy's robust value";
    EXPECT_LE(below, 1e-7) << "trial " << trial;
    ++trial;
  }
}

// The solver cases and, every other one, the same problem with δ = 0 (only the cost floor
// keeps the fixed point unique there).
std::vector<SolverCase> policy_cases() {
  std::vector<SolverCase> cases = solver_cases();
  const size_t n = cases.size();
  for (size_t k = 0; k < n; k += 2) {
    SolverCase c = cases[k];
    c.delta = Eigen::MatrixXd::Zero(c.delta.rows(), c.delta.cols());
    cases.push_back(std::move(c));
  }
  return cases;
}

// Policy steps (a GMRES solve of the policy's linear evaluation, kept only if the next sweep
// is monotone) against plain Jacobi run to 1e-13: never above, within the tolerance below,
// and the stored policy's independent evaluation at or above every reported value.
TEST(Solver, PolicyStepsNeverAboveJacobiAndWithinToleranceBelow) {
  int trial = 0, runs = 0, upper_certified = 0;
  std::int64_t accepted = 0, rejected = 0, sweeps_with = 0, sweeps_without = 0;
  double largest_gap = 0.0;
  for (const SolverCase& c : policy_cases()) {
    const Pieces& p = c.pieces;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    ASSERT_TRUE(reference.converged && reference.evaluation_converged) << trial;
    for (double tolerance : {1e-6, 1e-9}) {
      for (bool gauss_seidel : {false, true}) {
        RobustDpSettings s;
        s.tolerance = tolerance;
        s.gauss_seidel = gauss_seidel;
        ASSERT_TRUE(s.policy_steps) << "policy steps are the default";
        // These small problems converge fast: take steps whatever the rate, from a change of 0.1 on.
        s.policy_min_remaining = 0;
        s.policy_start = 0.1;
        const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
        ASSERT_TRUE(r.converged) << trial;
        EXPECT_TRUE(r.certified) << trial;
        EXPECT_EQ(r.evaluation_iterations, 0) << trial;
        EXPECT_LE(r.policy_sweeps, r.iterations);
        accepted += r.policy_steps_accepted;
        rejected += r.policy_steps_rejected;
        double above = 0.0, below = 0.0;
        for (size_t k = 0; k < r.value.size(); ++k) {
          above = std::max(above, r.value[k] - reference.value[k]);
          below = std::max(below, reference.value[k] - r.value[k]);
        }
        EXPECT_LE(above, 1e-11) << "trial " << trial << " tolerance " << tolerance << " GS " << gauss_seidel;
        EXPECT_LE(below, 300 * tolerance) << "trial " << trial << " tolerance " << tolerance << " GS " << gauss_seidel;
        const std::vector<double> truth = evaluate_stored_policy(p, c.successors, c.delta, r);
        for (size_t k = 0; k < r.value.size(); ++k)
          ASSERT_LE(r.value[k], truth[k] + 1e-12) << "trial " << trial << " slot " << k << ": above the stored policy's value";
        // The interval check after a policy step starts from the step's own move (docs/solver.md):
        // whatever the start, a certified upper value lies above the fixed point.
        ++runs;
        if (r.upper_certified) {
          ++upper_certified;
          for (size_t k = 0; k < r.value.size(); ++k)
            ASSERT_GE(r.upper_value[k], reference.value[k] - 1e-11) << "trial " << trial << " slot " << k << ": upper below the fixed point";
          EXPECT_LE(r.gap, 1000 * tolerance) << "trial " << trial << " tolerance " << tolerance << " GS " << gauss_seidel;
          largest_gap = std::max(largest_gap, r.gap / tolerance);
        }
        if (tolerance == 1e-6 && !gauss_seidel) {
          sweeps_with += r.sweeps();
          RobustDpSettings without = s;
          without.policy_steps = false;
          sweeps_without += robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, without).sweeps();
        }
      }
    }
    ++trial;
  }
  std::printf("policy steps on %d problems: %lld kept, %lld refused; sweeps at 1e-6 %lld (without policy steps %lld); "
              "upper bound certified in %d of %d runs, largest gap %.3g tolerances\n", trial,
              static_cast<long long>(accepted), static_cast<long long>(rejected), static_cast<long long>(sweeps_with),
              static_cast<long long>(sweeps_without), upper_certified, runs, largest_gap);
  EXPECT_GT(accepted, 0) << "no policy step was taken: this test would not see a wrong one";
  EXPECT_EQ(upper_certified, runs) << "the interval check after policy steps failed somewhere";
}

// A margin κ < 0 makes every candidate solve x = A x + b + |κ|: above the policy's fixed point,
// so T̃ of it falls below it somewhere and only the check sweep keeps it out. Without that check
// the values would be above the Jacobi reference (or the run would end uncertified).
TEST(Solver, PolicyStepAboveTheFixedPointIsRefusedByItsCheck) {
  int trial = 0;
  std::int64_t rejected = 0;
  for (const SolverCase& c : policy_cases()) {
    const Pieces& p = c.pieces;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    RobustDpSettings s;
    s.tolerance = 1e-9;
    s.extrapolate = false;
    s.policy_margin = -1e-3;
    s.policy_min_remaining = 0;
    s.policy_start = 0.1;
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
    EXPECT_TRUE(r.certified) << trial;
    EXPECT_EQ(r.evaluation_iterations, 0) << trial;
    rejected += r.policy_steps_rejected;
    for (size_t k = 0; k < r.value.size(); ++k)
      ASSERT_LE(r.value[k], reference.value[k] + 1e-11) << "trial " << trial << " slot " << k;
    ++trial;
  }
  EXPECT_GT(rejected, 0) << "no candidate was refused";
}

TEST(Solver, RejectedExtrapolationsKeepTheCertificate) {
  // θ = 40: every extrapolation overshoots the fixed point, so the sweep after it is
  // not monotone and the step is undone; the result must still be a certified lower bound.
  int rejected = 0, trial = 0;
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    RobustDpSettings s;
    s.tolerance = 1e-9;
    s.extrapolation_damping = 40.0;
    s.policy_steps = false;  // extrapolation alone
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
    EXPECT_TRUE(r.certified);
    rejected += static_cast<int>(r.extrapolations_rejected);
    for (size_t k = 0; k < r.value.size(); ++k) EXPECT_LE(r.value[k], reference.value[k] + 1e-11) << trial << " " << k;
    ++trial;
  }
  EXPECT_GT(rejected, 0) << "the overshooting steps were not detected";
}

TEST(Solver, IterationCapAtAnyPointKeepsCertifiedValues) {
  for (const SolverCase& c : solver_cases()) {
    const Pieces& p = c.pieces;
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, old_jacobi());
    for (std::int64_t cap = 1; cap <= 60; ++cap) {
      RobustDpSettings s;
      s.tolerance = 1e-12;
      s.max_iterations = cap;
      s.extrapolation_damping = 40.0;  // steps that fail their check
      const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, c.successors, c.delta, p.layers, s);
      EXPECT_TRUE(r.certified) << cap;
      for (size_t k = 0; k < r.value.size(); ++k) ASSERT_LE(r.value[k], reference.value[k] + 1e-11) << cap;
    }
  }
}

TEST(Solver, EveryRowPaysAStrictlyPositiveCost) {
  // The uniqueness lemma needs c_min > 0 on every row, also on empty or one-entry rows
  // and with δ = 0: the floor is explicit, and the rounding slack is positive anyway.
  static_assert(cost_floor > 0.0);
  EXPECT_GT(rounding_slack(0, 1), 0.0);
  // Rows of mass exactly 1 into the target (hand-made transitions, δ = 0, ε = 0): every
  // active slot's value is 1 − slack − floor, strictly below 1 − cost_floor.
  std::mt19937_64 rng(31);
  Pieces p = pieces_of(random_problem_text(rng, 1, "F p1"));
  const std::int64_t N = p.grid.num_cells;
  std::int64_t target = -1;
  for (std::int64_t c = 0; c < N && target < 0; ++c)
    if (p.grid.center(c)(0) > 1.0 && p.grid.center(c)(0) < 3.0) target = c;
  ASSERT_GE(target, 0);
  for (TransitionMatrix& P : p.abs.transitions) {
    std::vector<Eigen::Triplet<double, std::int32_t>> entries;
    for (std::int64_t c = 0; c < N; ++c) entries.emplace_back(static_cast<std::int32_t>(c), static_cast<std::int32_t>(target), 1.0);
    P.setZero();
    P.setFromTriplets(entries.begin(), entries.end());
  }
  const RobustDpResult r =
      robust_dynamic_program(p.abs, p.dfa, successors_for(p, {0.0}), Eigen::MatrixXd::Zero(1, 1), p.layers, tight());
  int checked = 0;
  for (size_t k = 0; k < r.value.size(); ++k) {
    if (r.input[k] < 0) continue;
    EXPECT_LE(r.value[k], 1.0 - cost_floor - rounding_slack(1, 1) + 1e-16) << k;
    EXPECT_GT(r.value[k], 1.0 - 1e-12) << k;
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(Solver, BoundedSpecificationNeedsHorizonPlusAFewSweeps) {
  // A chain DFA, whose values are exact after one sweep per step.
  // "p2 never holds at steps 0..6" written with next operators (G[0,6] !p2).
  std::string formula = "!p2";
  for (int step = 1; step <= 6; ++step) formula = "!p2 & X(" + formula + ")";
  std::mt19937_64 rng(17);
  for (bool fixed : {false, true}) {
    const Pieces p = pieces_of(random_problem_text(rng, 2, formula, 2, fixed));
    const auto succ = successors_for(p, radii_for(2));
    const Eigen::MatrixXd delta = random_delta(rng, 2);
    ASSERT_EQ(p.dfa.num_active(), 7) << "a chain of 7 active states (steps 0..6)";
    RobustDpSettings s;
    const RobustDpResult r = robust_dynamic_program(p.abs, p.dfa, succ, delta, p.layers, s);
    const RobustDpResult reference = robust_dynamic_program(p.abs, p.dfa, succ, delta, p.layers, old_jacobi());
    EXPECT_TRUE(r.certified);
    double largest = 0.0;  // over active slots (accepting ones hold 1)
    for (size_t k = 0; k < r.value.size(); ++k)
      if (r.input[k] >= 0) largest = std::max(largest, r.value[k]);
    EXPECT_GT(largest, 0.3) << "not a vacuous problem";
    EXPECT_GE(r.sweeps(), 7) << "values need one sweep per step";
    EXPECT_LE(r.sweeps(), 7 + 2) << "horizon: 7 active states in a chain, and one interval check sweep";
    EXPECT_TRUE(r.upper_certified) << "the depth margin absorbs the rounding of exactly converged slots";
    EXPECT_LE(r.gap, 1e-4);
    std::printf("bounded specification (%s switching): %lld sweeps\n", fixed ? "fixed" : "optimised", static_cast<long long>(r.sweeps()));
    for (size_t k = 0; k < r.value.size(); ++k) EXPECT_NEAR(r.value[k], reference.value[k], 1e-15);
  }
}

// Values, policy and sweep counts do not depend on the thread count, in every mode,
// with extrapolation steps taken.
TEST(Solver, IdenticalWithOneAndTwoThreadsInEveryMode) {
  std::mt19937_64 rng(23);
  const std::string text = random_problem_text(rng, 2, "F(p1 & F p3)", 2);
  Problem problem = parse_problem(text);
  problem.model.A(0, 1) = problem.model.A(1, 0) = 0.0;
  const LinearModel model = make_linear_model(problem.model);
  const Grid grid = make_grid(problem, model);
  const Eigen::MatrixXd inputs = make_input_points(problem.input_space, problem.input_points);
  const Dfa dfa = problem_dfa(problem);
  const LayerStructure layers = make_layer_structure(problem, model, grid, dfa);
  const Eigen::MatrixXd outputs = grid.centers() * model.C.transpose();
  std::vector<EpsilonSuccessors> succ;
  for (double r : radii_for(2)) succ.push_back(epsilon_successors(dfa, outputs, r, problem.regions));
  const Eigen::MatrixXd delta = random_delta(rng, 2);
  const Abstraction exact = build_abstraction(model, grid, inputs, 1e-12, std::int64_t{1} << 32);
  const SeparableAbstraction separable = build_separable_abstraction(model, grid, inputs, 1e-12, std::int64_t{1} << 32);
  SnappedAbstraction snapped = build_snapped_abstraction(model, grid, inputs, 1e-12, std::int64_t{1} << 32);
  snapped.parallel_threshold = 0;
  SeparableAbstraction separable_parallel = separable;
  separable_parallel.parallel_threshold = 0;
  RobustDpSettings s;
  s.tolerance = 1e-9;  // the smallest with policy steps
  s.min_parallel_cells = 0;
  s.adaptive_threads = false;  // really 2 threads in every sweep
  s.row_cells = grid.cells[1];  // the policy steps' sums per axis-0 row, rows in parallel
  const int saved = omp_get_max_threads();
  auto both = [&](auto&& run, const char* mode) {
    omp_set_num_threads(1);
    const RobustDpResult one = run();
    omp_set_num_threads(2);
    const RobustDpResult two = run();
    omp_set_num_threads(saved);
    EXPECT_GT(one.extrapolations_accepted + one.extrapolations_rejected + one.policy_steps_accepted, 0) << mode;
    EXPECT_GT(one.policy_steps_accepted, 0) << mode;
    EXPECT_EQ(one.policy_steps_accepted, two.policy_steps_accepted) << mode;
    EXPECT_EQ(one.policy_steps_rejected, two.policy_steps_rejected) << mode;
    EXPECT_EQ(one.policy_sweeps, two.policy_sweeps) << mode;
    EXPECT_EQ(one.value, two.value) << mode;
    EXPECT_EQ(one.input, two.input) << mode;
    EXPECT_EQ(one.next_layer, two.next_layer) << mode;
    EXPECT_EQ(one.iterations, two.iterations) << mode;
    EXPECT_EQ(one.extrapolations_accepted, two.extrapolations_accepted) << mode;
    EXPECT_EQ(one.upper_iterations, two.upper_iterations) << mode;
    EXPECT_EQ(one.upper_certified, two.upper_certified) << mode;
    EXPECT_EQ(one.upper_value, two.upper_value) << mode;
    EXPECT_EQ(one.gap, two.gap) << mode;
  };
  both([&] { return robust_dynamic_program(exact, dfa, succ, delta, layers, s); }, "exact");
  both([&] { return robust_dynamic_program(separable_parallel, dfa, succ, delta, layers, s); }, "separable");
  both([&] { return robust_dynamic_program(snapped, dfa, succ, delta, layers, s); }, "snapped");
}

// ---- The paper's car park (SPEC §9) -------------------------------------

PolicyTable carpark(const std::string& file) {
  return make_policy_table(synthesize(load_problem(test::source_path("experiments/" + file))));
}

// The certified gap reaches the policy file and comes back: written, validated and read.
TEST(CarPark, CertifiedGapIsStoredInThePolicyFile) {
  const Synthesis s = synthesize(load_problem(test::source_path("experiments/carpark1d.toml")));
  ASSERT_TRUE(s.dp.upper_certified);
  EXPECT_GE(s.dp.gap, 0.0);
  EXPECT_LE(s.dp.gap, 1e-2);
  const PolicyTable t = make_policy_table(s);
  EXPECT_EQ(t.gap, s.dp.gap);
  const std::string path = test::make_temp_dir("certified_gap") + "/carpark.policy.h5";
  write_policy_file(path, t);
  const PolicyTable back = read_policy_file(path);
  EXPECT_EQ(back.gap, s.dp.gap);
  EXPECT_EQ(back.upper_iterations, s.dp.upper_iterations);
  EXPECT_GT(back.upper_iterations, 0);
}

TEST(CarPark, PaperClaims) {
  const PolicyTable layer1 = carpark("carpark1d_layer1.toml");
  const PolicyTable layer2 = carpark("carpark1d_layer2.toml");
  const PolicyTable fixed = carpark("carpark1d_fixed.toml");
  const PolicyTable optimal = carpark("carpark1d.toml");
  const std::int64_t N = optimal.num_cells();
  ASSERT_EQ(N, 200);
  for (std::int64_t c = 0; c < N; ++c) {
    const double x = optimal.centers(c, 0);
    const auto k = static_cast<size_t>(c);
    // Layer 1 alone (ε = 0.5 with P1 one unit wide) gives 0 outside P1.
    if (x < 5.0 || x > 6.0) {
      EXPECT_EQ(layer1.initial_lower_bound[k], 0.0) << "x = " << x;
    }
    EXPECT_GE(optimal.initial_lower_bound[k], layer1.initial_lower_bound[k] - 1e-12) << "x = " << x;
    EXPECT_GE(optimal.initial_lower_bound[k], layer2.initial_lower_bound[k] - 1e-12) << "x = " << x;
    EXPECT_GE(optimal.initial_lower_bound[k], fixed.initial_lower_bound[k] - 1e-12) << "x = " << x;
  }
  const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(1, -8.0);
  const double b1 = initial_decision(layer1, x0).lower_bound, b2 = initial_decision(layer2, x0).lower_bound;
  const double bf = initial_decision(fixed, x0).lower_bound, bo = initial_decision(optimal, x0).lower_bound;
  EXPECT_GT(bo, b1 + 1e-3);
  EXPECT_GT(bo, b2 + 1e-3);
  EXPECT_GE(bo, bf - 1e-12);
  EXPECT_GT(bf, b2) << "the paper's fixed strategy beats layer 2 alone far from P1";
  // Layer 2 alone is positive but decays away from P1.
  EXPECT_GT(b2, 0.0);
  EXPECT_LT(b2, initial_decision(layer2, Eigen::VectorXd::Constant(1, 2.0)).lower_bound);
}

// ---- Bad input ------------------------------------------------------------

std::string carpark_with(const std::string& extra_layers, const std::string& switching) {
  std::string text = test::read_file(test::source_path("experiments/carpark1d_layer1.toml"));
  text = text.substr(0, text.find("[[layers]]"));
  return text + extra_layers + switching;
}

TEST(RobustDpInput, RuleNamingMissingLayerIsRefused) {
  const std::string text = carpark_with("[[layers]]\nepsilon = 0.5\n",
                                        "[switching]\nmode = \"fixed\"\n[[switching.rules]]\nfrom = 1\nto = 3\n");
  try {
    parse_problem(text, "bad.toml");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("switching.rules[1].to"), std::string::npos) << e.what();
  }
}

TEST(RobustDpInput, EmptyCoverIsRefused) {
  const Problem p = parse_problem(carpark_with("[[layers]]\nepsilon = 0.5\ncover = { lower = [20.0], upper = [30.0] }\n", ""), "bad.toml");
  try {
    synthesize(p);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("layers[1].cover"), std::string::npos) << e.what();
    EXPECT_EQ(e.kind(), ErrorKind::bad_input);
  }
}

TEST(RobustDpInput, FixedStrategyWithAGapIsRefused) {
  const Problem p = parse_problem(
      carpark_with("[[layers]]\nepsilon = 0.5\n[[layers]]\nepsilon = 0.2\n",
                   "[switching]\nmode = \"fixed\"\n[[switching.rules]]\nfrom = 1\nto = 1\nregion = { lower = [-10.0], upper = [0.0] }\n"
                   "[[switching.rules]]\nfrom = 2\nto = 2\n"),
      "bad.toml");
  try {
    synthesize(p);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no rule applies to layer 1"), std::string::npos) << m;
    EXPECT_NE(m.find("switching.rules"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace mlsr
