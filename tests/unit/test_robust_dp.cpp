// The multi-layered robust DP (SPEC §6) against independent truth: a dense
// product-MDP solver, Monte-Carlo runs of the abstract model under the stored
// policy, monotonicity in δ and ε, and the paper's claims on the car park.
#include <omp.h>

#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "common/abstraction.hpp"
#include "common/dfa.hpp"
#include "common/epsilon_labels.hpp"
#include "common/error.hpp"
#include "common/grid.hpp"
#include "common/model.hpp"
#include "common/problem.hpp"
#include "support/test_support.hpp"
#include "synth/layer_structure.hpp"
#include "synth/robust_dp.hpp"
#include "synth/synthesis.hpp"

namespace mlsr {
namespace {

// A small random problem: 1-D or 2-D, a handful of cells and inputs.
std::string random_problem_text(std::mt19937_64& rng, int dim, const std::string& formula, int layers = 1) {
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

// ---- The paper's car park (SPEC §9) -------------------------------------

PolicyTable carpark(const std::string& file) {
  return make_policy_table(synthesize(load_problem(test::source_path("experiments/" + file))));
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
