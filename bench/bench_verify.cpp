// Verifier throughput (SPEC §8): coupled steps of M̂‖M per second on the 1-D car park
// (carpark1d.toml, optimised bi-layered policy) for 1 and 2 threads, and the time of
// the CI soundness run (the four car-park problems, synthesis + 2,000 samples on every
// 4th cell, 2 threads). Counter `steps_per_second` = simulated coupled steps / wall time.
#include <benchmark/benchmark.h>

#include <string>

#include "common/problem.hpp"
#include "synth/synthesis.hpp"
#include "verify/verifier.hpp"

namespace {

const mlsr::PolicyTable& carpark() {
  static const mlsr::PolicyTable table = mlsr::make_policy_table(
      mlsr::synthesize(mlsr::load_problem(std::string(MLSR_SOURCE_DIR) + "/experiments/carpark1d.toml")));
  return table;
}

void BM_CoupledSteps(benchmark::State& state) {
  const mlsr::PolicyTable& table = carpark();
  mlsr::VerifyOptions o;
  o.samples = 2000;
  o.every = 1;
  o.seed = 1;
  o.threads = static_cast<int>(state.range(0));
  o.recorded_states = 0;
  std::int64_t steps = 0;
  for (auto _ : state) {
    const mlsr::VerifyResult r = mlsr::verify_policy(table, o);
    steps += r.exits.total_steps;
    benchmark::DoNotOptimize(r.pass);
  }
  state.counters["steps_per_second"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
  state.counters["threads"] = static_cast<double>(o.threads);
}
BENCHMARK(BM_CoupledSteps)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_SoundnessRun(benchmark::State& state) {
  const char* problems[] = {"carpark1d_layer1", "carpark1d_layer2", "carpark1d_fixed", "carpark1d"};
  mlsr::VerifyOptions o;
  o.samples = 2000;
  o.every = 4;
  o.seed = 20240601;
  o.threads = 2;
  for (auto _ : state)
    for (const char* p : problems) {
      const mlsr::PolicyTable t = mlsr::make_policy_table(mlsr::synthesize(
          mlsr::load_problem(std::string(MLSR_SOURCE_DIR) + "/experiments/" + p + ".toml")));
      benchmark::DoNotOptimize(mlsr::verify_policy(t, o).pass);
    }
}
BENCHMARK(BM_SoundnessRun)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace
