// Synthesis benchmarks (issue 5): the car-park bi-layered synthesis end to end
// (abstraction, DFA, quantification, DP), and the DP alone, with the problem
// size, sweeps and peak memory as counters.
//   build-bench/bench_synthesis --benchmark_counters_tabular=true
#include <omp.h>

#include <benchmark/benchmark.h>

#include "common/memory.hpp"
#include "synth/synthesis.hpp"

namespace {

mlsr::Problem carpark(const char* file) {
  return mlsr::load_problem(std::string(MLSR_SOURCE_DIR) + "/experiments/" + file);
}

void report(benchmark::State& state, const mlsr::Synthesis& s) {
  state.counters["cells"] = static_cast<double>(s.grid.num_cells);
  state.counters["inputs"] = static_cast<double>(s.inputs.rows());
  state.counters["layers"] = s.problem.num_layers();
  state.counters["nonzeros"] = static_cast<double>(s.stored_entries);
  state.counters["sweeps"] = static_cast<double>(s.dp.iterations + s.dp.evaluation_iterations);
  state.counters["ms_per_sweep"] = 1e3 * s.seconds.dp / static_cast<double>(s.dp.iterations + s.dp.evaluation_iterations);
  state.counters["peak_MiB"] = static_cast<double>(mlsr::peak_resident_bytes()) / (1 << 20);
  state.counters["threads"] = omp_get_max_threads();
}

void BM_CarparkSynthesis(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const mlsr::Problem problem = carpark("carpark1d.toml");
  mlsr::Synthesis last;
  for (auto _ : state) {
    last = mlsr::synthesize(problem);
    benchmark::DoNotOptimize(last.dp.value.data());
  }
  report(state, last);
}
BENCHMARK(BM_CarparkSynthesis)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_CarparkDp(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const mlsr::Synthesis s = mlsr::synthesize(carpark("carpark1d.toml"));
  mlsr::RobustDpSettings settings;
  settings.tolerance = s.problem.synthesis_tolerance;
  for (auto _ : state) {
    auto r = mlsr::robust_dynamic_program(s.abstraction, s.dfa, s.successors, s.delta, s.layers, settings);
    benchmark::DoNotOptimize(r.value.data());
  }
  report(state, s);
}
BENCHMARK(BM_CarparkDp)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace
