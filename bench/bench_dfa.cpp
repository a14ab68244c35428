// Time of the specification stage (SPEC §4) for the SPEC §9 car park: the DFA of
// `!p2 U p1` and the ε-labels Q⁺_ε for 200 cells on [−10, 10] (centres −9.95 …
// 9.95, C = 1), regions p1 = [5, 6], p2 = [6, 10], ε = 0.5 and 0.1984.
//
//   BM_CarParkSpecification/threads: DFA + both ε-label tables, end to end
//   BM_BuildDfa/formula:             DFA construction alone, a few formulas
//   BM_EpsilonSuccessors2D/cells/threads: ε-labels on a cells×cells grid in ℝ²
//   BM_Specification/<problem>/threads:T: for each problem file of bench_common.hpp,
//       the DFA, the ε-labels of every layer on the grid's centres and the layer
//       structure (what synthesis does before the abstraction)
//
// Counters: dfa_states, cells, successor_entries (and dim, inputs, layers, active,
// threads, peak_MiB for the problem files).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <string>
#include <vector>

#include "bench_common.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/spec/problem.hpp"

namespace {

mlsr::Region region(const std::string& name, std::vector<double> lower, std::vector<double> upper) {
  mlsr::Region r;
  r.name = name;
  r.box.lower = Eigen::Map<Eigen::VectorXd>(lower.data(), static_cast<Eigen::Index>(lower.size()));
  r.box.upper = Eigen::Map<Eigen::VectorXd>(upper.data(), static_cast<Eigen::Index>(upper.size()));
  return r;
}

void BM_CarParkSpecification(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const std::vector<mlsr::Region> regions = {region("p1", {5.0}, {6.0}),
                                             region("p2", {6.0}, {10.0})};
  Eigen::MatrixXd outputs(200, 1);
  for (int i = 0; i < 200; ++i) outputs(i, 0) = -9.95 + 0.1 * i;
  std::int64_t entries = 0;
  int states = 0;
  for (auto _ : state) {
    const mlsr::Dfa dfa = mlsr::build_dfa("!p2 U p1", {"p1", "p2"});
    const auto layer1 = mlsr::epsilon_successors(dfa, outputs, 0.5, regions);
    const auto layer2 = mlsr::epsilon_successors(dfa, outputs, 0.1984, regions);
    benchmark::DoNotOptimize(layer1.states.data());
    benchmark::DoNotOptimize(layer2.states.data());
    entries = static_cast<std::int64_t>(layer1.states.size() + layer2.states.size());
    states = dfa.num_states;
  }
  state.counters["dfa_states"] = states;
  state.counters["cells"] = 200;
  state.counters["successor_entries"] = static_cast<double>(entries);
}
BENCHMARK(BM_CarParkSpecification)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

const std::vector<std::string> formulas = {
    "!p2 U p1",
    "F(p1 & (!p2 U p3))",
    "(!p3 U p1) & (!p3 U p2) & F (p4 & X p4)",
    "F (p1 & X (p2 & X (p3 & X (p4 & X F p5))))",
};

void BM_BuildDfa(benchmark::State& state) {
  const std::string& formula = formulas[static_cast<std::size_t>(state.range(0))];
  const mlsr::Formula parsed = mlsr::parse_formula(formula);
  const std::vector<std::string> ap = mlsr::formula_atoms(parsed);
  int states = 0;
  for (auto _ : state) {
    const mlsr::Dfa dfa = mlsr::build_dfa(formula, ap);
    states = dfa.num_states;
    benchmark::DoNotOptimize(dfa.transitions.data());
  }
  state.SetLabel(formula);
  state.counters["dfa_states"] = states;
}
BENCHMARK(BM_BuildDfa)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond);

void BM_EpsilonSuccessors2D(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  omp_set_num_threads(static_cast<int>(state.range(1)));
  const std::vector<mlsr::Region> regions = {region("a", {0, 0}, {2, 2}),
                                             region("b", {2, 0}, {4, 2}),
                                             region("c", {-5, -5}, {-1, 3})};
  const mlsr::Dfa dfa = mlsr::build_dfa("!c U (a & X b)", {"a", "b", "c"});
  Eigen::MatrixXd outputs(static_cast<Eigen::Index>(n) * n, 2);
  const double width = 20.0 / n;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      outputs.row(static_cast<Eigen::Index>(i) * n + j) << -10 + (i + 0.5) * width,
          -10 + (j + 0.5) * width;
  std::int64_t entries = 0;
  for (auto _ : state) {
    const auto successors = mlsr::epsilon_successors(dfa, outputs, 0.3, regions);
    entries = static_cast<std::int64_t>(successors.states.size());
    benchmark::DoNotOptimize(successors.states.data());
  }
  state.counters["cells"] = static_cast<double>(n) * n;
  state.counters["successor_entries"] = static_cast<double>(entries);
}
BENCHMARK(BM_EpsilonSuccessors2D)
    ->Args({200, 1})
    ->Args({200, 2})
    ->Args({1000, 2})
    ->Unit(benchmark::kMillisecond);

void specification(benchmark::State& state, const std::string& name, int threads) {
  mlsr_bench::reset_peak_rss();
  const auto problem = mlsr_bench::load(state, name);
  if (!problem) return;
  mlsr_bench::Threads team(threads);
  std::shared_ptr<const mlsr_bench::Prepared> p;
  for (auto _ : state) {
    p.reset();
    p = mlsr_bench::prepare_problem(name, *problem);
    benchmark::DoNotOptimize(p->successors.data());
  }
  std::int64_t entries = 0;
  for (const auto& s : p->successors) entries += static_cast<std::int64_t>(s.states.size());
  mlsr_bench::size_counters(state, *p);
  state.counters["successor_entries"] = static_cast<double>(entries);
  mlsr_bench::common_counters(state, threads);
}

[[maybe_unused]] const bool registered = [] {
  for (const std::string& name : mlsr_bench::all_problems())
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark(("BM_Specification/" + name + "/threads:" + std::to_string(threads)).c_str(),
                                   [=](benchmark::State& state) { specification(state, name, threads); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
  return true;
}();

}  // namespace
