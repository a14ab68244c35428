// The fast abstraction modes (docs/abstraction-modes.md) against independent truth:
//  - separable = exact: the factorised expectation equals the exact sparse rows applied
//    to random value arrays to 1e-12 (1-D, 2-D, 3-D, with an offset and a general B),
//    and the full DP gives the same values and decisions;
//  - snapped: its expectation (convolution + lookup) matches a dense sum over the exact
//    Gaussian masses of its own abstraction, Π(Π(A x̂ + B û + a) + Bw ŵ), computed here
//    with our own Φ, never above it (truncation only removes mass) and within the
//    reported truncation bound below it; the verifier's x̂⁺ sampler draws from the
//    same kernel (Monte Carlo); the LMIs use the deviation box [−g, g];
//  - the auto choice, the refusal of "separable" for a coupled A, Gauss–Seidel below
//    the least fixed point, and the policy file's record of the method.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/abstraction_choice.hpp"
#include "common/core/error.hpp"
#include "common/model/grid.hpp"
#include "common/model/model.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "support/test_support.hpp"
#include "synth/relation/similarity_query.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/grid_model.hpp"

namespace mlsr {
namespace {

std::string number(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

// A small problem: state dimension from `space`, regions a (target) and b (avoid) as boxes.
Problem small_problem(const std::string& model, const std::string& space, const std::string& inputs,
                      const std::string& region_a, const std::string& region_b, double tolerance,
                      const std::string& method, const std::string& layers) {
  const std::string text = "[model]\n" + model + "\n[state_space]\n" + space + "\n[inputs]\n" + inputs +
                           "\n[abstraction]\ntolerance = " + number(tolerance) + "\nmethod = \"" + method +
                           "\"\n[spec]\nformula = \"!b U a\"\n[spec.regions.a]\n" + region_a +
                           "\n[spec.regions.b]\n" + region_b + "\n" + layers;
  return parse_problem(text, "modes_" + method + ".toml");
}

const char* kLayers1 = "[[layers]]\nepsilon = 0.6\n[[layers]]\nepsilon = 0.3\n";
const char* kLayersCoupled = "[[layers]]\nepsilon = 2.0\n[[layers]]\nepsilon = 1.4\n";

Problem diagonal_2d(const std::string& method, double tolerance = 1e-14) {
  return small_problem(
      "A = [[0.85, 0.0], [0.0, 0.7]]\nB = [[0.5, 0.2], [-0.1, 0.4]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n"
      "Bw = [[0.6, 0.0], [0.0, 0.45]]\noffset = [0.1, -0.05]",
      "lower = [-3.0, -2.0]\nupper = [3.0, 2.5]\ncells = [15, 11]", "lower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [3, 2]",
      "lower = [1.0, -0.5]\nupper = [2.5, 1.0]", "lower = [-1.0, 1.2]\nupper = [0.5, 2.5]", tolerance, method, kLayers1);
}

Problem coupled_2d(const std::string& method, double tolerance = 1e-12) {
  return small_problem(
      "A = [[0.8, 0.25], [-0.15, 0.75]]\nB = [[0.6, 0.0], [0.1, 0.5]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n"
      "Bw = [[0.5, 0.0], [0.0, 0.4]]\noffset = [0.05, 0.0]",
      "lower = [-3.0, -2.0]\nupper = [3.0, 2.5]\ncells = [14, 12]", "lower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [3, 3]",
      "lower = [1.0, -0.5]\nupper = [2.5, 1.0]", "lower = [-1.0, 1.2]\nupper = [0.5, 2.5]", tolerance, method, kLayersCoupled);
}

std::vector<double> random_values(std::int64_t cells, int K, const std::vector<std::uint8_t>& inside,
                                  std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> v(static_cast<size_t>(cells * K));
  for (std::int64_t c = 0; c < cells; ++c)
    for (int k = 0; k < K; ++k) v[static_cast<size_t>(c * K + k)] = inside[static_cast<size_t>(c)] ? u(rng) : 0.0;
  return v;
}

// Σ_x̂' P(x̂'|x̂,û) v(x̂', k) from the exact sparse rows.
double exact_expectation(const Abstraction& a, int u, std::int64_t cell, const std::vector<double>& v, int K, int k) {
  const TransitionMatrix& P = a.transitions[static_cast<size_t>(u)];
  double sum = 0.0;
  for (TransitionMatrix::InnerIterator it(P, cell); it; ++it) sum += it.value() * v[static_cast<size_t>(it.col() * K + k)];
  return sum;
}

void expect_separable_equals_exact(const Problem& p) {
  const LinearModel model = make_linear_model(p.model);
  const Grid grid = make_grid(p, model);
  const Eigen::MatrixXd inputs = make_input_points(p.input_space, p.input_points);
  const Abstraction exact = build_abstraction(model, grid, inputs, p.truncation_tolerance, std::int64_t{1} << 32);
  const SeparableAbstraction sep = build_separable_abstraction(model, grid, inputs, p.truncation_tolerance, std::int64_t{1} << 32);
  const int K = 3;
  const std::vector<double> v = random_values(grid.num_cells, K, grid.inside, 7);
  std::vector<double> out(v.size()), scratch(v.size());
  double worst = 0.0;
  for (int u = 0; u < exact.num_inputs(); ++u) {
    sep.expectation(u, v.data(), K, out.data(), scratch.data());
    for (std::int64_t cell = 0; cell < grid.num_cells; ++cell)
      for (int k = 0; k < K; ++k) {
        const double e = exact_expectation(exact, u, cell, v, K, k);
        worst = std::max(worst, std::abs(out[static_cast<size_t>(cell * K + k)] - e));
      }
  }
  EXPECT_LE(worst, 1e-12) << "separable differs from exact by " << worst;
  EXPECT_LE(sep.max_truncation_bound, 1e-12 * grid.dim() + 1e-14);
  EXPECT_GT(sep.slack, 0.0);
  EXPECT_LT(sep.slack, 1e-12);
}

TEST(SeparableAbstraction, EqualsExactIn1D) {
  const Problem p = small_problem("A = [[0.9]]\nB = [[0.5]]\nC = [[1.0]]\nBw = [[1.0]]\noffset = [0.3]",
                                  "lower = [-10.0]\nupper = [10.0]\ncells = [200]",
                                  "lower = [-1.0]\nupper = [1.0]\npoints = [7]", "lower = [5.0]\nupper = [6.0]",
                                  "lower = [6.0]\nupper = [10.0]", 1e-14, "separable", kLayers1);
  expect_separable_equals_exact(p);
}

TEST(SeparableAbstraction, EqualsExactIn2DWithGeneralB) { expect_separable_equals_exact(diagonal_2d("separable")); }

TEST(SeparableAbstraction, EqualsExactIn3D) {
  const Problem p = small_problem(
      "A = [[0.9, 0.0, 0.0], [0.0, 0.6, 0.0], [0.0, 0.0, 1.05]]\nB = [[0.5, 0.1], [0.0, 0.3], [0.2, -0.2]]\n"
      "C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nBw = [[0.5, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.7]]",
      "lower = [-2.0, -1.0, -3.0]\nupper = [2.0, 1.5, 3.0]\ncells = [7, 6, 9]",
      "lower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [2, 3]", "lower = [0.5, 0.0, 0.0]\nupper = [2.0, 1.5, 3.0]",
      "lower = [-2.0, -1.0, -3.0]\nupper = [-1.5, 1.5, 3.0]", 1e-14, "separable", kLayers1);
  expect_separable_equals_exact(p);
}

TEST(SeparableAbstraction, SynthesisEqualsExact) {
  const Synthesis exact = synthesize(diagonal_2d("exact"));
  const Synthesis sep = synthesize(diagonal_2d("separable"));
  ASSERT_EQ(exact.choice.method, AbstractionMethod::exact);
  ASSERT_EQ(sep.choice.method, AbstractionMethod::separable);
  ASSERT_EQ(exact.dp.value.size(), sep.dp.value.size());
  double worst = 0.0, largest = 0.0;
  for (size_t k = 0; k < exact.dp.value.size(); ++k) {
    worst = std::max(worst, std::abs(exact.dp.value[k] - sep.dp.value[k]));
    largest = std::max(largest, exact.dp.value[k] * (exact.dp.input[k] >= 0));
  }
  // The two differ only in rounding and in their rounding slacks (≤ 1e-13 per step).
  EXPECT_LE(worst, 1e-10);
  EXPECT_GT(largest, 0.3) << "the comparison must not be vacuous";
  EXPECT_EQ(exact.dp.iterations, sep.dp.iterations);
  // The δ's are those of the exact abstraction (same deviation set).
  EXPECT_LE((exact.delta - sep.delta).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(SeparableAbstraction, CoupledDynamicsAreRefusedWithTheEntry) {
  const Problem p = coupled_2d("separable");
  try {
    (void)synthesize(p);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("abstraction.method"), std::string::npos) << m;
    EXPECT_NE(m.find("diagonal"), std::string::npos) << m;
    EXPECT_NE(m.find("0.25"), std::string::npos) << m;
    EXPECT_EQ(e.kind(), ErrorKind::bad_input);
  }
}

// Dense snapped masses P(x̂' | x̂, û) over grid cells, from the raw problem (identity frame).
Eigen::VectorXd dense_snapped_row(const Problem& p, const Grid& grid, const Eigen::VectorXd& center,
                                  const Eigen::VectorXd& input) {
  const int n = grid.dim();
  const Eigen::VectorXd nominal = p.model.A * center + p.model.B * input + p.model.offset;
  Eigen::VectorXd snapped(n), sigma(n);
  for (int d = 0; d < n; ++d) {
    const double g = (p.state_space.upper(d) - p.state_space.lower(d)) / grid.cells[static_cast<size_t>(d)];
    snapped(d) = p.state_space.lower(d) + (std::floor((nominal(d) - p.state_space.lower(d)) / g) + 0.5) * g;
    sigma(d) = std::sqrt((p.model.Bw * p.model.Bw.transpose())(d, d));
  }
  Eigen::VectorXd row(grid.num_cells);
  for (std::int64_t cell = 0; cell < grid.num_cells; ++cell) {
    double m = 1.0;
    for (int d = 0; d < n; ++d) {
      const std::int64_t k = (cell / grid.strides[static_cast<size_t>(d)]) % grid.cells[static_cast<size_t>(d)];
      const double g = (p.state_space.upper(d) - p.state_space.lower(d)) / grid.cells[static_cast<size_t>(d)];
      const double lo = p.state_space.lower(d) + g * static_cast<double>(k);
      m *= test::normal_mass((lo - snapped(d)) / sigma(d), (lo + g - snapped(d)) / sigma(d));
    }
    row(cell) = m;
  }
  return row;
}

Problem unstable_2d(double tolerance, bool contracting) {
  return small_problem(
      std::string(contracting ? "A = [[0.3, 0.1], [0.0, 0.25]]" : "A = [[2.5, 0.25], [-0.15, 2.4]]") +
      "\nB = [[0.6, 0.0], [0.1, 0.5]]\nC = [[1.0, 0.0], [0.0, 1.0]]\n"
      "Bw = [[0.5, 0.0], [0.0, 0.4]]",
      "lower = [-3.0, -2.0]\nupper = [3.0, 2.5]\ncells = [14, 12]", "lower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [3, 3]",
      "lower = [1.0, -0.5]\nupper = [2.5, 1.0]", "lower = [-1.0, 1.2]\nupper = [0.5, 2.5]", tolerance, "snapped",
      kLayersCoupled);
}

Problem coupled_3d() {
  return small_problem(
      "A = [[0.8, 0.2, 0.0], [0.0, 0.7, -0.15], [0.1, 0.0, 0.9]]\nB = [[0.5, 0.0], [0.0, 0.4], [0.2, 0.3]]\n"
      "C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nBw = [[0.5, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.6]]",
      "lower = [-2.0, -1.0, -3.0]\nupper = [2.0, 1.5, 3.0]\ncells = [6, 5, 7]",
      "lower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [2, 3]", "lower = [0.5, 0.0, 0.0]\nupper = [2.0, 1.5, 3.0]",
      "lower = [-2.0, -1.0, -3.0]\nupper = [-1.5, 1.5, 3.0]", 1e-10, "snapped", kLayersCoupled);
}

TEST(SnappedAbstraction, KernelMatchesExactGaussianMassesOfItsAbstraction) {
  int beyond_total = 0, narrower = 0;
  for (const double tolerance : {1e-12, 1e-4, -1.0, -2.0, -3.0}) {
    // −1: an expanding A, whose nominal points leave the grid by more than the kernel;
    // −2: a strongly contracting A, whose nominal points cover less than the grid;
    // −3: a coupled 3-D system (three axis rotations in the convolution).
    const Problem p = tolerance > 0    ? coupled_2d("snapped", tolerance)
                      : tolerance > -2.5 ? unstable_2d(1e-9, tolerance < -1.5)
                                         : coupled_3d();
    const LinearModel model = make_linear_model(p.model);
    ASSERT_FALSE(model.rotated);
    const Grid grid = make_grid(p, model);
    const Eigen::MatrixXd inputs = make_input_points(p.input_space, p.input_points);
    const SnappedAbstraction s =
        build_snapped_abstraction(model, grid, inputs, p.truncation_tolerance, std::int64_t{1} << 32);
    const int K = 2;
    const std::vector<double> v = random_values(grid.num_cells, K, grid.inside, 11);
    ASSERT_GE(s.workspace_cells, s.extended_num_cells);
    std::vector<double> G(static_cast<size_t>(s.workspace_cells * K)), scratch(G.size());
    s.convolve(v.data(), K, G.data(), scratch.data());
    double worst_above = -1.0, worst_below = 0.0;
    int lookups = 0, beyond = 0;
    for (std::int64_t cell = 0; cell < grid.num_cells; ++cell)
      for (int u = 0; u < inputs.rows(); ++u) {
        const Eigen::VectorXd row = dense_snapped_row(p, grid, grid.center(cell), inputs.row(u).transpose());
        const std::int32_t t = s.target[static_cast<size_t>(cell * inputs.rows() + u)];
        beyond += t < 0;
        for (int k = 0; k < K; ++k) {
          double dense = 0.0;
          for (std::int64_t c = 0; c < grid.num_cells; ++c) dense += row(c) * v[static_cast<size_t>(c * K + k)];
          const double fast = t < 0 ? 0.0 : G[static_cast<size_t>(static_cast<std::int64_t>(t) * K + k)];
          worst_above = std::max(worst_above, fast - dense);     // must be ≤ slack: never optimistic
          worst_below = std::max(worst_below, dense - fast);     // ≤ truncation bound + slack
          ++lookups;
        }
      }
    EXPECT_LE(worst_above, s.slack) << "tolerance " << tolerance;
    EXPECT_LE(worst_below, s.max_truncation_bound + s.slack) << "tolerance " << tolerance;
    if (p.truncation_tolerance < 1e-10) {
      EXPECT_LE(worst_below, 1e-11);
    }
    EXPECT_GT(lookups, 1000);
    std::printf("snapped %d-D, tolerance %g: kernel lengths %d, %d; %d lookups beyond the halo; max |fast − dense| %.3g\n",
                grid.dim(), p.truncation_tolerance, 2 * s.halo[0] + 1, 2 * s.halo[1] + 1, beyond,
                std::max(worst_above, worst_below));
    beyond_total += beyond;
    for (int d = 0; d < grid.dim(); ++d) narrower += s.extended_cells[static_cast<size_t>(d)] < grid.cells[static_cast<size_t>(d)];
  }
  EXPECT_GT(narrower, 0) << "an extended range narrower than the grid must be exercised";
  EXPECT_GT(beyond_total, 0) << "the lookups beyond the extended grid must be exercised";
}

TEST(SnappedAbstraction, VerifierSamplesTheSameKernel) {
  const Problem p = coupled_2d("snapped");
  const Synthesis s = synthesize(p);
  ASSERT_EQ(s.choice.method, AbstractionMethod::snapped);
  const PolicyTable table = make_policy_table(s);
  ASSERT_EQ(table.abstraction_method, "snapped");
  const GridModel model(table);
  ASSERT_TRUE(model.snapped);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal;
  const int samples = 20000;
  for (const std::int64_t cell : {std::int64_t{17}, std::int64_t{80}, std::int64_t{150}}) {
    for (const int u : {0, 4, 8}) {
      const Eigen::VectorXd row = dense_snapped_row(p, s.grid, s.grid.center(cell), s.inputs.row(u).transpose());
      std::vector<int> counts(static_cast<size_t>(s.grid.num_cells), 0);
      const Eigen::VectorXd z = s.grid.center(cell);
      double w[2], out[2], centre[2];
      for (int k = 0; k < samples; ++k) {
        w[0] = normal(rng);
        w[1] = normal(rng);
        model.abstract_successor(z.data(), u, w, out);
        const std::int64_t next = model.project(out, centre);
        if (next >= 0) ++counts[static_cast<size_t>(next)];
      }
      for (std::int64_t c = 0; c < s.grid.num_cells; ++c) {
        const double f = counts[static_cast<size_t>(c)] / static_cast<double>(samples);
        const double sd = std::sqrt(row(c) * (1 - row(c)) / samples);
        EXPECT_NEAR(f, row(c), 5.0 * sd + 2e-3) << "cell " << cell << " input " << u << " successor " << c;
      }
    }
  }
}

TEST(SnappedAbstraction, LmisUseTheDoubledDeviationBox) {
  const Problem p = coupled_2d("snapped");
  const LinearModel model = make_linear_model(p.model);
  const Grid grid = make_grid(p, model);
  const SimilarityInput snapped = similarity_input(p, model, grid, AbstractionMethod::snapped);
  const SimilarityInput exact = similarity_input(p, model, grid, AbstractionMethod::exact);
  EXPECT_TRUE(snapped.cell_widths.isApprox(2.0 * grid.widths));
  EXPECT_TRUE(exact.cell_widths.isApprox(grid.widths));
  const Synthesis s = synthesize(p);
  const Synthesis e = synthesize(coupled_2d("exact"));
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) EXPECT_GE(s.delta(i, j), e.delta(i, j) - 1e-9) << i << "," << j;
  std::printf("coupled 2-D: δ exact [%g %g; %g %g], snapped [%g %g; %g %g]\n", e.delta(0, 0), e.delta(0, 1),
              e.delta(1, 0), e.delta(1, 1), s.delta(0, 0), s.delta(0, 1), s.delta(1, 0), s.delta(1, 1));
  ASSERT_LT(s.delta(0, 0), 1.0) << "the comparison must not be vacuous";
  EXPECT_GT(s.delta(0, 0), e.delta(0, 0) + 1e-3);
}

// `mlsr run`'s trade-off sweep of a snapped policy uses the snapped deviation box
// [−g, g] (built here by hand), not the exact one [−g/2, g/2], which would understate δ.
TEST(SnappedAbstraction, TradeoffSweepUsesTheDoubledDeviationBox) {
  const Synthesis s = synthesize(coupled_2d("snapped"));
  ASSERT_EQ(s.choice.method, AbstractionMethod::snapped);
  const int points = 5;
  const std::vector<SweepPoint> sweep = tradeoff_sweep(s, points);
  SimilarityInput half;
  half.A = s.model.A;
  half.Bw = s.model.Bw;
  half.C = s.model.C;
  half.cell_widths = s.grid.widths;
  half.lambda_grid = s.problem.lambda_grid;
  SimilarityInput doubled = half;
  doubled.cell_widths = 2.0 * s.grid.widths;
  const std::vector<double> epsilons = sweep_epsilons(1.4 / 4, 2.0 * 1.5, points);  // the layers' ε: 2.0 and 1.4
  const std::vector<SweepPoint> want = sweep_self_pair(doubled, epsilons), loose = sweep_self_pair(half, epsilons);
  ASSERT_EQ(sweep.size(), want.size());
  int tighter = 0, feasible = 0;
  for (size_t k = 0; k < sweep.size(); ++k) {
    EXPECT_DOUBLE_EQ(sweep[k].epsilon, epsilons[k]);
    EXPECT_EQ(sweep[k].feasible, want[k].feasible) << k;
    EXPECT_NEAR(sweep[k].delta, want[k].delta, 1e-9) << "ε = " << epsilons[k];
    feasible += want[k].feasible;
    tighter += sweep[k].delta > loose[k].delta + 1e-6;
  }
  EXPECT_GT(feasible, 0) << "the comparison must not be vacuous";
  EXPECT_GT(tighter, 0) << "no ε where the box ±g gives a larger δ than ±g/2";
}

// The worst case of ‖(A + Bw F) x_Δ − β‖_D over ‖x_Δ‖_D = ε (sampled densely) and the
// vertices β of box[−w/2, w/2].
double worst_next_distance(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Bw, const Eigen::MatrixXd& F,
                           const Eigen::MatrixXd& D, double epsilon, const Eigen::VectorXd& widths) {
  const Eigen::MatrixXd L = D.llt().matrixL();  // D = L Lᵀ, ‖x‖_D = ‖Lᵀ x‖
  const Eigen::MatrixXd closed = A + Bw * F;
  double worst = 0.0;
  for (int k = 0; k < 20000; ++k) {
    const double angle = 2.0 * M_PI * k / 20000.0;
    const Eigen::Vector2d v(std::cos(angle), std::sin(angle));
    const Eigen::VectorXd x = epsilon * L.transpose().triangularView<Eigen::Upper>().solve(v);
    for (int b = 0; b < 4; ++b) {
      const Eigen::Vector2d beta((b & 1 ? 0.5 : -0.5) * widths(0), (b & 2 ? 0.5 : -0.5) * widths(1));
      worst = std::max(worst, (L.transpose() * (closed * x - beta)).norm());
    }
  }
  return worst;
}

// Why the snapped mode needs its own LMIs: the gain computed for the exact deviation box
// does not keep the relation invariant under the snapped x̂⁺, the snapped one does.
TEST(SnappedAbstraction, ExactModeGainIsNotInvariantForTheSnappedDeviation) {
  const Problem p = coupled_2d("snapped");
  const LinearModel model = make_linear_model(p.model);
  const Grid grid = make_grid(p, model);
  SimilarityInput exact_input = similarity_input(p, model, grid, AbstractionMethod::exact);
  SimilarityInput snapped_input = similarity_input(p, model, grid, AbstractionMethod::snapped);
  const LayerSimilarity exact = quantify_layers(exact_input);
  snapped_input.D = exact.set.D;  // the same D: only the deviation set differs
  const LayerSimilarity snapped = quantify_layers(snapped_input);
  const double epsilon = p.layers[0].epsilon;
  const Eigen::VectorXd doubled = 2.0 * grid.widths;
  const double with_exact_gain = worst_next_distance(model.A, model.Bw, exact.F[0][0], exact.set.D, epsilon, doubled);
  const double with_snapped_gain = worst_next_distance(model.A, model.Bw, snapped.F[0][0], exact.set.D, epsilon, doubled);
  std::printf("layer 1 self-pair, β ∈ box[−g, g]: worst ‖x_Δ⁺‖_D = %.5f (exact-box gain), %.5f (snapped gain), ε = %g\n",
              with_exact_gain, with_snapped_gain, epsilon);
  EXPECT_GT(with_exact_gain, epsilon * (1 + 1e-3));
  EXPECT_LE(with_snapped_gain, epsilon * (1 + 1e-6));
}

// The rule of common/abstraction/abstraction_choice.hpp, restated from the fields of the choice.
AbstractionMethod documented_rule(const AbstractionChoice& c, bool separable_applies, bool separable_fits) {
  const bool use_separable = separable_applies && separable_fits && (!c.exact_fits || c.separable_seconds < c.exact_seconds);
  const double tight = use_separable ? c.separable_seconds : c.exact_seconds;
  const AbstractionMethod first = (!use_separable && !c.exact_fits) || tight > auto_sweep_seconds ? AbstractionMethod::snapped
                                  : use_separable            ? AbstractionMethod::separable
                                                             : AbstractionMethod::exact;
  // The block mode's second look: it fits, its whole DP is within auto_dp_seconds, and it is
  // cheaper than the tight mode taken (or none was).
  if (c.block_applies && c.block_fits && c.block_seconds <= auto_dp_seconds / static_cast<double>(c.expected_sweeps) &&
      (first == AbstractionMethod::snapped || c.block_seconds < tight))  // tight: of the mode taken
    return AbstractionMethod::block;
  return first;
}

TEST(AbstractionChoice, AutoFollowsTheDocumentedRuleOnMeasuredCosts) {
  // Grids from tiny to large, diagonal and coupled A, 1-D to 3-D, two memory limits:
  // every branch of the rule is reached, and the choice is the rule's.
  int picked[4] = {0, 0, 0, 0};
  for (int n : {1, 2, 3})
    for (bool coupled : {false, true})
      for (int cells : {8, 40, 200, 1000})
        for (std::int64_t limit : {std::int64_t{1} << 30, std::int64_t{16} << 30}) {
          if (n == 1 && coupled) continue;
          if (n == 3 && cells > 200) continue;
          LinearModel model;
          model.A = 0.9 * Eigen::MatrixXd::Identity(n, n);
          if (coupled) model.A(0, n - 1) = 0.1;
          model.B = Eigen::MatrixXd::Identity(n, n);
          model.C = Eigen::MatrixXd::Identity(n, n);
          model.offset = Eigen::VectorXd::Zero(n);
          model.noise_std = Eigen::VectorXd::Constant(n, 0.45);
          model.Bw = model.noise_std.asDiagonal();
          model.frame = Eigen::MatrixXd::Identity(n, n);
          Problem p;
          p.state_space = {Eigen::VectorXd::Constant(n, -6.0), Eigen::VectorXd::Constant(n, 6.0)};
          p.cells.assign(static_cast<size_t>(n), cells);
          p.model.A = model.A;
          const Grid grid = make_grid(p, model);
          const Eigen::MatrixXd inputs = make_input_points({Eigen::VectorXd::Constant(n, -1.0), Eigen::VectorXd::Constant(n, 1.0)},
                                                           std::vector<int>(static_cast<size_t>(n), 3));
          const AbstractionChoice c =
              choose_abstraction_method(AbstractionMethod::automatic, model, grid, inputs, 1e-6, 4, limit);
          const bool applies = !coupled && n >= 2;
          const bool fits = estimate_separable_bytes(grid, model, inputs.rows(), 1e-6) <= limit;
          EXPECT_EQ(c.method, documented_rule(c, applies, fits)) << c.reason;
          EXPECT_DOUBLE_EQ(c.exact_seconds, c.exact_work * exact_seconds_per_multiply_add);
          EXPECT_DOUBLE_EQ(c.separable_seconds, c.separable_work * separable_seconds_per_multiply_add);
          EXPECT_DOUBLE_EQ(c.snapped_seconds, c.snapped_work * snapped_seconds_per_multiply_add);
          EXPECT_EQ(c.separable_work > 0, applies) << c.reason;
          EXPECT_EQ(c.block_applies, coupled && n == 3) << c.reason;  // blocks {x1, x3} {x2}
          ++picked[static_cast<int>(c.method == AbstractionMethod::exact       ? 0
                                    : c.method == AbstractionMethod::separable ? 1
                                    : c.method == AbstractionMethod::snapped   ? 2
                                                                               : 3)];
          EXPECT_NE(c.reason.find(abstraction_method_name(c.method)), std::string::npos) << c.reason;
        }
  EXPECT_GT(picked[0], 0) << "exact never picked";
  EXPECT_GT(picked[1], 0) << "separable never picked";
  EXPECT_GT(picked[2], 0) << "snapped never picked";
  EXPECT_GT(picked[3], 0) << "block never picked";
}

TEST(AbstractionChoice, SeparableEstimateBoundsTheKernelsWork) {
  // The estimate is what the kernel really does (SeparableAbstraction::sweep_multiply_adds,
  // counted from its factor rows): never below, at most 35% above.
  for (const bool shared : {true, false})
    for (int cells : {30, 90}) {
      Problem p = diagonal_2d("separable", 1e-6);
      p.cells = {cells, cells + 7};
      const LinearModel model = make_linear_model(p.model);
      const Grid grid = make_grid(p, model);
      Eigen::MatrixXd inputs = make_input_points(p.input_space, p.input_points);
      LinearModel m = model;
      if (shared) m.B = Eigen::MatrixXd(m.B.diagonal().asDiagonal());
      const SeparableAbstraction s = build_separable_abstraction(m, grid, inputs, 1e-6, std::int64_t{1} << 32);
      EXPECT_EQ(separable_stage_groups(m, inputs), s.num_stage_groups);
      EXPECT_EQ(s.num_stage_groups < s.num_inputs(), shared);
      const int K = 3;
      const double estimate = estimate_separable_work(grid, m, inputs.rows(), s.num_stage_groups, 1e-6, K);
      const double actual = s.sweep_multiply_adds(K);
      EXPECT_GE(estimate, actual) << cells;
      EXPECT_LE(estimate, 1.35 * actual) << cells;
      const AbstractionChoice c = choose_abstraction_method(AbstractionMethod::automatic, m, grid, inputs, 1e-6, K,
                                                            std::int64_t{1} << 32);
      EXPECT_DOUBLE_EQ(c.separable_work, estimate);
    }
}

TEST(AbstractionChoice, AutoPicksForTheExperiments) {
  auto choice = [](const std::string& file) {
    const Problem p = load_problem(test::source_path("experiments/" + file));
    const LinearModel model = make_linear_model(p.model);
    return problem_abstraction_choice(p, model, make_grid(p, model), problem_dfa(p), std::int64_t{16} << 30);
  };
  // The 1-D car park: exact (separable is the same rows in another layout).
  EXPECT_EQ(choice("carpark1d.toml").method, AbstractionMethod::exact);
  // 200 × 200 × 49 and 400 × 400 × 9 with A = 0.9 I: exact does not fit, separable costs
  // below the limit per sweep.
  for (const char* file : {"carpark2d_200.toml", "package_delivery_400.toml"}) {
    const AbstractionChoice c = choice(file);
    EXPECT_EQ(c.method, AbstractionMethod::separable) << file << ": " << c.reason;
    EXPECT_FALSE(c.exact_fits) << c.reason;
    EXPECT_NE(c.reason.find("does not fit"), std::string::npos) << c.reason;
  }
  // Coupled A: snapped for the 3-D box (exact far too large), exact for a small coupled model.
  EXPECT_EQ(choice("box3d_100.toml").method, AbstractionMethod::snapped);
  const Problem p = coupled_2d("auto");
  const LinearModel model = make_linear_model(p.model);
  EXPECT_EQ(problem_abstraction_choice(p, model, make_grid(p, model), problem_dfa(p)).method, AbstractionMethod::exact);
}

TEST(GaussSeidel, StaysBelowTheLeastFixedPointAndConvergesFaster) {
  Problem jacobi = load_problem(test::source_path("experiments/carpark1d.toml"));
  jacobi.synthesis_tolerance = 1e-12;  // close to the least fixed point
  Problem gs = load_problem(test::source_path("experiments/carpark1d.toml"));
  gs.gauss_seidel = true;
  const Synthesis a = synthesize(jacobi);
  // The sweep orderings alone: policy steps (Jacobi products) would blur the comparison.
  SynthesisOptions orderings_only;
  orderings_only.policy_steps = false;
  const Synthesis b = synthesize(gs, orderings_only);
  ASSERT_TRUE(a.dp.converged);
  ASSERT_TRUE(b.dp.converged);
  double worst = 0.0, gap = 0.0;
  for (size_t k = 0; k < a.dp.value.size(); ++k) {
    if (a.dp.input[k] < 0) continue;
    // The Gauss–Seidel policy's value cannot exceed the optimum (Jacobi, tight tolerance).
    worst = std::max(worst, b.dp.value[k] - a.dp.value[k]);
    gap = std::max(gap, a.dp.value[k] - b.dp.value[k]);
  }
  EXPECT_LE(worst, 1e-9);
  EXPECT_LE(gap, 1e-4);
  Problem loose = jacobi;
  loose.synthesis_tolerance = gs.synthesis_tolerance;
  const Synthesis c = synthesize(loose, orderings_only);
  EXPECT_LT(b.dp.iterations + b.dp.evaluation_iterations, c.dp.iterations + c.dp.evaluation_iterations);
  std::printf("car park sweeps: Jacobi %lld + %lld, Gauss–Seidel %lld + %lld\n",
              static_cast<long long>(c.dp.iterations), static_cast<long long>(c.dp.evaluation_iterations),
              static_cast<long long>(b.dp.iterations), static_cast<long long>(b.dp.evaluation_iterations));
}

TEST(PolicyFile, RecordsTheAbstractionMethod) {
  const std::string dir = test::make_temp_dir("modes_policy");
  const Synthesis s = synthesize(coupled_2d("snapped"));
  write_policy_file(dir + "/p.h5", make_policy_table(s));
  const PolicyTable t = read_policy_file(dir + "/p.h5");
  EXPECT_EQ(t.abstraction_method, "snapped");
  EXPECT_GT(t.max_truncation_bound, 0.0);
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

TEST(AbstractionModesCli, InfoReportsTheChoiceAndPerModeMemory) {
  // A fixed memory limit (16 GiB), so that the answer does not depend on the host's memory.
  const test::CommandResult r =
      test::run_mlsr("info " + test::source_path("experiments/box3d_100.toml") + " --memory-limit 16 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"abstraction_method\": \"snapped\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"fits_in_memory\": false"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"num_dfa_states\": 3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"snapped_bytes_bound\""), std::string::npos) << r.out;
}

TEST(AbstractionModesCli, SeparableForACoupledModelIsABadInput) {
  const std::string dir = test::make_temp_dir("modes_cli");
  std::string text = test::read_file(test::source_path("experiments/box3d_100.toml"));
  const std::string key = "method = \"auto\"";
  ASSERT_NE(text.find(key), std::string::npos);
  text.replace(text.find(key), key.size(), "method = \"separable\"");
  test::write_file(dir + "/p.toml", text);
  const test::CommandResult r = test::run_mlsr("synth " + dir + "/p.toml -o " + dir + "/p.h5");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("abstraction.method = \"separable\" needs A diagonal"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("p.toml"), std::string::npos) << r.err;
  std::ifstream policy(dir + "/p.h5");
  EXPECT_FALSE(policy.good()) << "nothing may be written on bad input";
}

}  // namespace
}  // namespace mlsr

namespace mlsr {
namespace {

TEST(AbstractionModesCli, DynamicProgramTooLargeIsRefusedBeforeAllocating) {
  const std::string dir = test::make_temp_dir("modes_dp_memory");
  std::string text = test::read_file(test::source_path("experiments/box3d_100.toml"));
  const std::string key = "cells = [100, 100, 100]";
  ASSERT_NE(text.find(key), std::string::npos);
  text.replace(text.find(key), key.size(), "cells = [200, 200, 200]");
  test::write_file(dir + "/big.toml", text);
  const test::CommandResult r = test::run_mlsr("synth " + dir + "/big.toml -o " + dir + "/big.h5 --memory-limit 1");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("the dynamic program needs about"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("8000000 cells × 2 layers × 1 active DFA states"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("memory limit of 1.0 GiB"), std::string::npos) << r.err;
  std::ifstream policy(dir + "/big.h5");
  EXPECT_FALSE(policy.good());
}

}  // namespace
}  // namespace mlsr
