// Similarity quantification timings (SPEC §5; targets):
//   car-park two-layer quantification (D given)           target < 0.2 s
//   one 4-D pair, 16 vertices, 100 λ values (grid search)  target < 2 s
// plus the joint-λ pair and the D computation for the same 4-D system.
// plus, for the problem files (bench_common.hpp):
//   BM_Quantify/<problem>   quantify_layers on the problem's similarity input, with
//       the deviation box of the method the synthesis picks automatically (snapped:
//       box[−g, g], else box[−g/2, g/2]); D computed unless the file fixes it.
//       Counters: dim, cells, layers, vertices (2^n of the deviation box), given_D,
//       infeasible (pairs with δ = 1); label: the method.
// Single-threaded by construction: CSDP calls are serialised.
#include <benchmark/benchmark.h>

#include <random>
#include <string>

#include "bench_common.hpp"
#include "synth/relation/similarity.hpp"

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

void quantify_problem(benchmark::State& state, const std::string& name) {
  const auto problem = mlsr_bench::load(state, name);
  if (!problem) return;
  const mlsr::LinearModel model = mlsr::make_linear_model(problem->model);
  const mlsr::Grid grid = mlsr::make_grid(*problem, model);
  const mlsr::Dfa dfa = mlsr::problem_dfa(*problem);
  const int active = dfa.num_active();
  const Eigen::MatrixXd inputs = mlsr::make_input_points(problem->input_space, problem->input_points);
  const mlsr::AbstractionChoice choice = mlsr::choose_abstraction_method(
      problem->abstraction_method, model, grid, inputs.rows(), problem->truncation_tolerance,
      problem->num_layers() * active, mlsr::default_memory_limit_bytes());
  const mlsr::SimilarityInput input = mlsr::similarity_input(*problem, model, grid, choice.method);
  int infeasible = 0;
  for (auto _ : state) {
    const mlsr::LayerSimilarity s = mlsr::quantify_layers(input);
    infeasible = static_cast<int>((s.delta.array() >= 1.0).count());
    benchmark::DoNotOptimize(s.delta.data());
  }
  state.counters["dim"] = grid.dim();
  state.counters["cells"] = static_cast<double>(grid.num_cells);
  state.counters["layers"] = problem->num_layers();
  state.counters["vertices"] = static_cast<double>(1ll << grid.dim());
  state.counters["given_D"] = problem->D ? 1 : 0;
  state.counters["infeasible"] = infeasible;
  state.SetLabel(mlsr_bench::method_name(choice.method));
}

[[maybe_unused]] const bool registered = [] {
  for (const std::string& name : mlsr_bench::all_problems())
    benchmark::RegisterBenchmark(("BM_Quantify/" + name).c_str(),
                                 [=](benchmark::State& state) { quantify_problem(state, name); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  return true;
}();

}  // namespace
