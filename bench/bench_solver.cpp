// The DP solver (docs/solver.md) side by side with the old one, and 1 vs 2 threads
// next to a busy neighbour.
//
//   BM_Solver/<problem>/<solver>/threads:T   synthesize(problem) with
//       old:       value iteration, then evaluation of the extracted policy from 0 (two phases);
//       certified: value iteration alone, the last monotone sweep certifies (no phase 2);
//       extrapolated: certified + extrapolation steps (the previous default);
//       new:       extrapolated + policy steps (GMRES, the default of mlsr synth).
//     Counters: sweeps (phase 1 + 2 + interval check), iterations, evaluation_iterations,
//     upper_iterations, gap (−1: no certified upper bound), accepted / rejected
//     extrapolations, s_dp, s_total, bound_x0 (lower bound at the problem's initial state),
//     max_diff_old (largest |value − old value| over all slots, from the old run of the
//     same problem, which runs first), certified.
//   BM_BusyNeighbour/<problem>/threads:T     the new solver's synthesize(problem) while one
//     extra thread of this process spins on a core for the whole run (a busy neighbour on
//     a 2-core machine); s_total next to the quiet BM_Solver/<problem>/new figures.
//
// Problems: package_delivery_400 (snapped), carpark2d_200 (snapped), carpark1d_1000
// (experiments/carpark1d.toml on 1000 cells, exact), package_delivery_400_separable
// (method = "separable").
#include <atomic>
#include <cmath>
#include <map>
#include <string>
#include <thread>

#include "bench_common.hpp"

namespace {

using namespace mlsr_bench;

std::optional<mlsr::Problem> solver_problem(benchmark::State& state, const std::string& name) {
  if (name == "carpark1d_1000") {
    auto p = load(state, "carpark1d");
    if (!p) return p;
    p->cells = {1000};
    p->name = name;
    return p;
  }
  if (name == "package_delivery_400_separable") {
    auto p = load(state, "package_delivery_400");
    if (!p) return p;
    p->abstraction_method = mlsr::AbstractionMethod::separable;
    p->name = name;
    return p;
  }
  return load(state, name);
}

// The old run's values per problem, for max_diff_old.
std::map<std::string, std::vector<double>>& old_values() {
  static std::map<std::string, std::vector<double>> values;
  return values;
}

void solver_run(benchmark::State& state, const std::string& name, const std::string& solver, int threads,
                bool busy_neighbour) {
  reset_peak_rss();
  const auto problem = solver_problem(state, name);
  if (!problem) return;
  mlsr::SynthesisOptions options;
  options.extrapolate = solver == "new" || solver == "extrapolated";
  options.policy_steps = solver == "new";
  options.force_policy_evaluation = solver == "old";
  Threads team(threads);
  std::atomic<bool> stop{false};
  std::thread spinner;
  if (busy_neighbour)
    spinner = std::thread([&stop] {
      volatile double x = 1.0;
      while (!stop.load(std::memory_order_relaxed)) x = x * 1.0000001 + 1e-9;
    });
  mlsr::Synthesis last;
  double total = 0.0;
  for (auto _ : state) {
    const auto start = Clock::now();
    try {
      last = mlsr::synthesize(*problem, options);
    } catch (const std::exception& e) {
      stop = true;
      if (spinner.joinable()) spinner.join();
      state.SkipWithError(e.what());
      return;
    }
    total = seconds_since(start);
    benchmark::DoNotOptimize(last.dp.value.data());
  }
  stop = true;
  if (spinner.joinable()) spinner.join();
  if (solver == "old" && !busy_neighbour) old_values()[name] = last.dp.value;
  double diff = -1.0;
  if (const auto it = old_values().find(name); it != old_values().end() && it->second.size() == last.dp.value.size()) {
    diff = 0.0;
    for (size_t k = 0; k < last.dp.value.size(); ++k) diff = std::max(diff, std::abs(last.dp.value[k] - it->second[k]));
  }
  const mlsr::PolicyTable table = mlsr::make_policy_table(last);
  state.counters["cells"] = static_cast<double>(last.grid.num_cells);
  state.counters["sweeps"] = static_cast<double>(last.dp.sweeps());
  state.counters["iterations"] = static_cast<double>(last.dp.iterations);
  state.counters["evaluation_iterations"] = static_cast<double>(last.dp.evaluation_iterations);
  state.counters["accepted"] = static_cast<double>(last.dp.extrapolations_accepted);
  state.counters["rejected"] = static_cast<double>(last.dp.extrapolations_rejected);
  state.counters["policy_kept"] = static_cast<double>(last.dp.policy_steps_accepted);
  state.counters["policy_refused"] = static_cast<double>(last.dp.policy_steps_rejected);
  state.counters["policy_sweeps"] = static_cast<double>(last.dp.policy_sweeps);
  state.counters["certified"] = last.dp.certified ? 1 : 0;
  state.counters["upper_iterations"] = static_cast<double>(last.dp.upper_iterations);
  state.counters["gap"] = last.dp.upper_certified ? last.dp.gap : -1.0;
  state.counters["s_dp"] = last.seconds.dp;
  state.counters["s_total"] = total;
  state.counters["bound_x0"] =
      problem->initial_state ? mlsr::initial_decision(table, *problem->initial_state).lower_bound : -1.0;
  state.counters["max_diff_old"] = diff;
  state.counters["threads"] = threads;
  state.SetLabel(mlsr::abstraction_method_name(last.choice.method));
}

[[maybe_unused]] const bool registered = [] {
  const std::vector<std::string> problems = {"carpark1d_1000", "package_delivery_400", "carpark2d_200",
                                             "package_delivery_400_separable"};
  for (const std::string& name : problems) {
    for (const std::string solver : {"old", "certified", "extrapolated", "new"})
      for (int threads : {1, 2}) {
        if (name == "package_delivery_400_separable" && solver != "new") continue;  // minutes each
        const std::string id = "BM_Solver/" + name + "/" + solver + "/threads:" + std::to_string(threads);
        benchmark::RegisterBenchmark(id.c_str(), [=](benchmark::State& state) {
          solver_run(state, name, solver, threads, false);
        })->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
      }
    if (name == "carpark2d_200" || name == "package_delivery_400")
      for (int threads : {1, 2}) {
        const std::string id = "BM_BusyNeighbour/" + name + "/threads:" + std::to_string(threads);
        benchmark::RegisterBenchmark(id.c_str(), [=](benchmark::State& state) {
          solver_run(state, name, "new", threads, true);
        })->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
      }
  }
  return true;
}();

}  // namespace
