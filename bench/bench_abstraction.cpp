// Time and memory of building the abstraction M̂ (SPEC §3, docs/abstraction-modes.md).
//
//   BM_Build/<problem>/<method>/threads:T   one abstraction of the given method
//       (exact | separable | snapped) from the prepared problem, T = 1, 2 threads, on
//       every problem of bench_common.hpp. Exact is skipped where its bound exceeds
//       MLSR_BENCH_EXACT_GIB (default 4 GiB), separable where A is not diagonal.
//   BM_Exact2DScaling/cells/threads      the exact 2-D car park (A = 0.9 I, B = 0.7 I,
//       C = Bw = I, X = [−10, 10]², 7×7 inputs, tolerance 1e-9) on cells×cells grids.
//
// Counters: the problem sizes (dim, cells, inputs, layers, dfa_states, active),
// stored_entries (transitions / factor entries / targets), table_MiB (stored
// tables), bound_MiB (the pre-allocation estimate of the method), threads, peak_MiB (VmHWM
// since the start of this benchmark). The label is the method.
#include <string>

#include "bench_common.hpp"

namespace {

using namespace mlsr_bench;

void build_benchmark(benchmark::State& state, const std::string& name, mlsr::AbstractionMethod method,
                     int threads) {
  reset_peak_rss();
  const auto p = prepared(state, name);
  if (!p) return;
  const std::string why = not_applicable(*p, method);
  if (!why.empty()) {
    state.SkipWithError(why.c_str());
    return;
  }
  Threads team(threads);
  std::int64_t entries = 0, bytes = 0;
  for (auto _ : state) {
    Built b;
    try {
      build_into(b, *p, method);
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      break;
    }
    entries = b.stored_entries;
    bytes = b.bytes;
    benchmark::DoNotOptimize(b);
  }
  size_counters(state, *p);
  state.counters["stored_entries"] = static_cast<double>(entries);
  state.counters["table_MiB"] = mib(bytes);
  state.counters["bound_MiB"] = mib(estimated_bytes(*p, method));
  common_counters(state, threads);
  state.SetLabel(method_name(method));
}

[[maybe_unused]] const bool registered = [] {
  for (const std::string& name : all_problems())
    for (mlsr::AbstractionMethod method : methods())
      for (int threads : {1, 2}) {
        const std::string id = "BM_Build/" + name + "/" + method_name(method) + "/threads:" + std::to_string(threads);
        auto* b = benchmark::RegisterBenchmark(
            id.c_str(), [=](benchmark::State& state) { build_benchmark(state, name, method, threads); });
        b->Unit(is_large(name) ? benchmark::kSecond : benchmark::kMillisecond)->UseRealTime();
        if (is_large(name)) b->Iterations(1);
      }
  return true;
}();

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

void BM_Exact2DScaling(benchmark::State& state) {
  reset_peak_rss();
  const mlsr::Problem problem = carpark2d(static_cast<int>(state.range(0)));
  const int threads = static_cast<int>(state.range(1));
  const mlsr::LinearModel model = mlsr::make_linear_model(problem.model);
  const mlsr::Grid grid = mlsr::make_grid(problem, model);
  const Eigen::MatrixXd inputs = mlsr::make_input_points(problem.input_space, problem.input_points);
  const mlsr::AbstractionSize size =
      mlsr::estimate_abstraction_size(grid, model, inputs.rows(), problem.truncation_tolerance);
  Threads team(threads);
  std::int64_t entries = 0, bytes = 0;
  for (auto _ : state) {
    mlsr::Abstraction abs = mlsr::build_abstraction(model, grid, inputs, problem.truncation_tolerance,
                                                    mlsr::default_memory_limit_bytes());
    entries = abs.nonzeros();
    bytes = exact_bytes(abs);
    benchmark::DoNotOptimize(abs);
  }
  state.counters["dim"] = 2;
  state.counters["cells"] = static_cast<double>(grid.num_cells);
  state.counters["inputs"] = static_cast<double>(inputs.rows());
  state.counters["stored_entries"] = static_cast<double>(entries);
  state.counters["table_MiB"] = mib(bytes);
  state.counters["bound_MiB"] = mib(size.bytes_bound);
  common_counters(state, threads);
  state.SetLabel("exact");
}
BENCHMARK(BM_Exact2DScaling)
    ->ArgNames({"cells", "threads"})
    ->Args({20, 1})
    ->Args({20, 2})
    ->Args({40, 1})
    ->Args({40, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
