// Verifier throughput (SPEC §8): coupled steps of M̂‖M per second, and the time of the
// CI soundness run.
//
//   BM_CoupledSteps/threads:T   the 1-D car park (carpark1d.toml, optimised bi-layered
//       policy), 2,000 samples from every cell centre, T = 1, 2 threads (as before).
//   BM_CoupledSteps/<problem>/threads:T   every other problem of bench_common.hpp: its
//       synthesised policy (auto abstraction; synthesis once per problem, untimed),
//       2,000 samples from each of ~64 cell centres (every K-th inside cell), T = 1, 2;
//       the large problems run once (their synthesis takes 10–60 s).
//   BM_SoundnessRun   the four car-park problems, synthesis + 2,000 samples on every 4th
//       cell, 2 threads.
// Counters: steps_per_second = simulated coupled steps / wall time, steps (per run),
// initial_states, samples, and the problem sizes (dim, cells, inputs, layers,
// dfa_states), threads, peak_MiB; the label is the policy's abstraction method.
#include <benchmark/benchmark.h>

#include <memory>
#include <string>

#include "bench_common.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace {

using namespace mlsr_bench;

struct Policy {
  std::string name;
  mlsr::PolicyTable table;
  std::int64_t inside_cells = 0;
};

// The synthesised policy of a problem (one-entry cache), or nullptr after SkipWithError.
std::shared_ptr<const Policy> policy(benchmark::State& state, const std::string& name) {
  static std::shared_ptr<Policy> cached;
  if (cached && cached->name == name) return cached;
  cached.reset();
  const auto problem = load(state, name);
  if (!problem) return nullptr;
  auto p = std::make_shared<Policy>();
  p->name = name;
  try {
    p->table = mlsr::make_policy_table(mlsr::synthesize(*problem));
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("skipped: ") + e.what()).c_str());
    return nullptr;
  }
  for (std::uint8_t in : p->table.inside) p->inside_cells += in;
  cached = p;
  return cached;
}

void coupled_steps(benchmark::State& state, const std::string& name, int threads, std::int64_t samples,
                   std::int64_t initial_states) {
  reset_peak_rss();
  const auto p = policy(state, name);
  if (!p) return;
  mlsr::VerifyOptions o;
  o.samples = samples;
  o.every = initial_states > 0 ? static_cast<int>(std::max<std::int64_t>(1, p->inside_cells / initial_states)) : 1;
  o.seed = 1;
  o.threads = threads;
  o.recorded_states = 0;
  std::int64_t steps = 0, runs = 0, states = 0;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = Clock::now();
    const mlsr::VerifyResult r = mlsr::verify_policy(p->table, o);
    seconds += seconds_since(start);
    steps += r.exits.total_steps;
    states = static_cast<std::int64_t>(r.states.size());
    ++runs;
    benchmark::DoNotOptimize(r.pass);
  }
  const mlsr::PolicyTable& t = p->table;
  state.counters["steps_per_second"] = seconds > 0 ? static_cast<double>(steps) / seconds : 0.0;
  state.counters["steps"] = runs > 0 ? static_cast<double>(steps / runs) : 0.0;
  state.counters["initial_states"] = static_cast<double>(states);
  state.counters["samples"] = static_cast<double>(samples);
  state.counters["dim"] = t.state_dim();
  state.counters["cells"] = static_cast<double>(t.num_cells());
  state.counters["inputs"] = static_cast<double>(t.inputs.rows());
  state.counters["layers"] = t.num_layers();
  state.counters["dfa_states"] = t.num_states();
  common_counters(state, threads);
  state.SetLabel(t.abstraction_method);
}

[[maybe_unused]] const bool registered = [] {
  for (int threads : {1, 2})
    benchmark::RegisterBenchmark(("BM_CoupledSteps/threads:" + std::to_string(threads)).c_str(),
                                 [=](benchmark::State& state) { coupled_steps(state, "carpark1d", threads, 2000, 0); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->Iterations(3);
  for (const std::string& name : all_problems()) {
    if (name == "carpark1d") continue;
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark(("BM_CoupledSteps/" + name + "/threads:" + std::to_string(threads)).c_str(),
                                   [=](benchmark::State& state) {
                                     coupled_steps(state, name, threads, 2000, 64);
                                   })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->Iterations(is_large(name) ? 1 : 3);
  }
  return true;
}();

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
  state.counters["threads"] = 2;
  state.counters["problems"] = 4;
}
BENCHMARK(BM_SoundnessRun)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace
