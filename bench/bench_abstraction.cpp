// Time and memory of building the abstraction M̂ (SPEC §3).
//
//   BM_CarPark1D/threads:   the SPEC §9 car park (200 cells, 7 inputs), 1 and 2 threads
//   BM_CarPark2D/cells/threads: the 2-D car park (A = 0.9 I, B = 0.7 I, C = Bw = I,
//       X = [−10, 10]², U = [−1, 1]² with 7×7 inputs) on cells×cells grids small
//       enough to build (200×200 is far beyond memory: see `mlsr info`).
//
// Counters: cells, inputs, nonzeros, bound_nonzeros (the pre-allocation
// estimate), peak_rss_MiB (VmHWM of the whole process so far).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <string>

#include "common/abstraction.hpp"
#include "common/grid.hpp"
#include "common/memory.hpp"
#include "common/model.hpp"
#include "common/problem.hpp"

namespace {

struct Setup {
  mlsr::Problem problem;
  mlsr::LinearModel model;
  mlsr::Grid grid;
  Eigen::MatrixXd inputs;
};

Setup make_setup(const mlsr::Problem& p) {
  Setup s{p, mlsr::make_linear_model(p.model), {}, {}};
  s.grid = mlsr::make_grid(p, s.model);
  s.inputs = mlsr::make_input_points(p.input_space, p.input_points);
  return s;
}

mlsr::Problem carpark2d(int cells) {
  mlsr::Problem p;
  p.model.A = 0.9 * Eigen::MatrixXd::Identity(2, 2);
  p.model.B = 0.7 * Eigen::MatrixXd::Identity(2, 2);
  p.model.C = Eigen::MatrixXd::Identity(2, 2);
  p.model.Bw = Eigen::MatrixXd::Identity(2, 2);
  p.model.offset = Eigen::VectorXd::Zero(2);
  p.model.noise_mean = Eigen::VectorXd::Zero(2);
  p.model.noise_cov = Eigen::MatrixXd::Identity(2, 2);
  p.state_space = {Eigen::VectorXd::Constant(2, -10.0), Eigen::VectorXd::Constant(2, 10.0)};
  p.cells = {cells, cells};
  p.input_space = {Eigen::VectorXd::Constant(2, -1.0), Eigen::VectorXd::Constant(2, 1.0)};
  p.input_points = {7, 7};
  p.truncation_tolerance = 1e-9;
  return p;
}

void run(benchmark::State& state, const Setup& s, int threads) {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  const mlsr::AbstractionSize size = mlsr::estimate_abstraction_size(
      s.grid, s.model, s.inputs.rows(), s.problem.truncation_tolerance);
  std::int64_t nonzeros = 0;
  for (auto _ : state) {
    mlsr::Abstraction abs = mlsr::build_abstraction(s.model, s.grid, s.inputs, s.problem.truncation_tolerance,
                                                    mlsr::default_memory_limit_bytes());
    nonzeros = abs.nonzeros();
    benchmark::DoNotOptimize(abs);
  }
  omp_set_num_threads(saved);
  state.counters["threads"] = threads;
  state.counters["cells"] = static_cast<double>(s.grid.num_cells);
  state.counters["inputs"] = static_cast<double>(s.inputs.rows());
  state.counters["nonzeros"] = static_cast<double>(nonzeros);
  state.counters["bound_nonzeros"] = static_cast<double>(size.nonzeros_bound);
  state.counters["bound_MiB"] = static_cast<double>(size.bytes_bound) / (1 << 20);
  state.counters["peak_rss_MiB"] = static_cast<double>(mlsr::peak_resident_bytes()) / (1 << 20);
}

void BM_CarPark1D(benchmark::State& state) {
  static const Setup s = make_setup(mlsr::load_problem(std::string(MLSR_SOURCE_DIR) + "/experiments/carpark1d.toml"));
  run(state, s, static_cast<int>(state.range(0)));
}
BENCHMARK(BM_CarPark1D)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_CarPark2D(benchmark::State& state) {
  const Setup s = make_setup(carpark2d(static_cast<int>(state.range(0))));
  run(state, s, static_cast<int>(state.range(1)));
}
BENCHMARK(BM_CarPark2D)
    ->ArgNames({"cells", "threads"})
    ->Args({20, 1})
    ->Args({20, 2})
    ->Args({40, 1})
    ->Args({40, 2})
    ->Unit(benchmark::kMillisecond);

}  // namespace
