// Similarity quantification timings (SPEC §5; targets from issue 4):
//   car-park two-layer quantification (D given)           target < 0.2 s
//   one 4-D pair, 16 vertices, 100 λ values (grid search)  target < 2 s
// plus the joint-λ pair and the D computation for the same 4-D system.
// Single-threaded by construction: CSDP calls are serialised.
#include <benchmark/benchmark.h>

#include <random>

#include "synth/similarity.hpp"

namespace {

mlsr::SimilarityInput carpark(bool given_d) {
  mlsr::SimilarityInput input;
  input.A = Eigen::MatrixXd::Constant(1, 1, 0.9);
  input.Bw = Eigen::MatrixXd::Constant(1, 1, 1.0);
  input.C = Eigen::MatrixXd::Constant(1, 1, 1.0);
  input.cell_widths = Eigen::VectorXd::Constant(1, 0.1);
  input.epsilon = {0.5, 0.1984};
  if (given_d) input.D = Eigen::MatrixXd::Constant(1, 1, 1.0);
  return input;
}

// A seeded stable 4-D system (spectral radius 0.8), full-rank noise, 2 outputs,
// all cell widths positive (2⁴ = 16 vertices).
mlsr::SimilarityInput four_dimensional() {
  std::mt19937_64 generator(4);
  std::normal_distribution<double> normal;
  auto random_matrix = [&](int rows, int cols) {
    Eigen::MatrixXd m(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) m(i, j) = normal(generator);
    return m;
  };
  mlsr::SimilarityInput input;
  const Eigen::MatrixXd A = random_matrix(4, 4);
  input.A = A * (0.8 / A.eigenvalues().cwiseAbs().maxCoeff());
  input.Bw = Eigen::MatrixXd::Identity(4, 4) + 0.5 * random_matrix(4, 4);
  input.C = random_matrix(2, 4) / 2.0;
  input.cell_widths = Eigen::Vector4d(0.1, 0.15, 0.08, 0.12);
  input.epsilon = {1.0, 0.6};
  input.lambda_grid = 100;
  return input;
}

void BM_CarparkTwoLayers(benchmark::State& state) {
  const mlsr::SimilarityInput input = carpark(true);
  for (auto _ : state) benchmark::DoNotOptimize(mlsr::quantify_layers(input));
}
BENCHMARK(BM_CarparkTwoLayers)->Unit(benchmark::kMillisecond);

void BM_CarparkTwoLayersComputedD(benchmark::State& state) {
  const mlsr::SimilarityInput input = carpark(false);
  for (auto _ : state) benchmark::DoNotOptimize(mlsr::quantify_layers(input));
}
BENCHMARK(BM_CarparkTwoLayersComputedD)->Unit(benchmark::kMillisecond);

void BM_FourDimensionalPair(benchmark::State& state, mlsr::LambdaSearch search) {
  const mlsr::SimilarityInput input = four_dimensional();
  const Eigen::MatrixXd D = mlsr::compute_weighting_matrix(input, input.epsilon[0]);
  int solves = 0;
  for (auto _ : state) {
    const mlsr::PairSimilarity pair = mlsr::quantify_pair(input, D, 1.0, 0.6, search);
    if (!pair.feasible) state.SkipWithError(("infeasible: " + pair.failure).c_str());
    solves = pair.sdp_solves;
  }
  state.counters["sdp_solves"] = solves;
}
BENCHMARK_CAPTURE(BM_FourDimensionalPair, grid100, mlsr::LambdaSearch::grid)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FourDimensionalPair, joint, mlsr::LambdaSearch::joint)
    ->Unit(benchmark::kMillisecond);

void BM_FourDimensionalComputeD(benchmark::State& state) {
  const mlsr::SimilarityInput input = four_dimensional();
  for (auto _ : state) benchmark::DoNotOptimize(mlsr::compute_weighting_matrix(input, 1.0));
}
BENCHMARK(BM_FourDimensionalComputeD)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace
