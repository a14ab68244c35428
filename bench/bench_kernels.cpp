// The DP kernels against the machine's roofline (issue 34, docs/benchmarks.md "Kernels"):
// every row measures one kernel and, in the same run and at the same thread count, the
// FMA peak and the triad bandwidth (bench_peaks.hpp), and prints
//   Gmadd_s   multiply-adds per second, counted from the kernel's structure (not timed work):
//             the block stage's own count (block_stage.hpp), the separable mode's
//             sweep_multiply_adds, the snapped stages' terms, the exact rows' entries × LA;
//   GBps      compulsory bytes per second: the arrays the kernel must read and write once
//             (source + target per stage; the exact rows' 12 B per entry); re-reads that the
//             cache may absorb are not counted, so this is a lower bound of the traffic;
//   peak_frac Gmadd_s / the FMA peak, bw_frac GBps / the triad; madd_per_B the arithmetic
//             intensity; the label names the nearer limit.
//
//   BM_BlockStage/inner:I/threads:T   block_stage on the rows of bas4d_box_block's block
//       {x2, x4} (1,400 states, input 0), every source value non-zero (no term skipped),
//       lines = 9,800 / I (the DP's two stages are inner = 7 lanes with 1,400 lines and
//       inner = 9,800 with one line).
//   BM_SeparableSweep/<problem>/threads:T   every input's expectation on two alternating
//       value arrays (so no stage result is reused across sweeps; within one, as in the DP).
//   BM_SnappedConvolve/<problem>/threads:T   one convolve (one per sweep in the DP).
//   BM_ExactSweep/cells:68/threads:T   one phase-1 sweep of robust_dynamic_program on the
//       exact 68² car park of bench_bandwidth (set-up included: a lower bound of the rate).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "bench_peaks.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/abstraction/block_stage.hpp"

namespace {

using namespace mlsr_bench;

struct Roofline {
  double peak = 0.0, triad = 0.0;
  int lanes = 1;
};

Roofline measure_roofline(int threads) {
  const FmaPeak f = fma_peak(threads);
  return {f.multiply_adds_per_second, triad_bandwidth(threads), f.lanes};
}

void roofline_counters(benchmark::State& state, const Roofline& r, double multiply_adds, double bytes,
                       double seconds) {
  const double rate = multiply_adds / seconds, bw = bytes / seconds;
  state.counters["Gmadd"] = multiply_adds / 1e9;
  state.counters["Gmadd_s"] = rate / 1e9;
  state.counters["GBps"] = bw / 1e9;
  state.counters["peak_Gmadd_s"] = r.peak / 1e9;
  state.counters["triad_GBps"] = r.triad / 1e9;
  state.counters["peak_frac"] = rate / r.peak;
  state.counters["bw_frac"] = bw / r.triad;
  state.counters["madd_per_B"] = multiply_adds / bytes;
  state.counters["simd_lanes"] = r.lanes;
  state.SetLabel(rate / r.peak >= bw / r.triad ? "nearer the FMA peak" : "nearer the bandwidth");
}

// Deterministic values in [1/64, 1], never 0 (no term of the block stage is skipped).
std::vector<double> test_values(std::int64_t n, std::uint64_t seed) {
  std::vector<double> v(static_cast<size_t>(n));
  std::uint64_t x = seed * 0x9E3779B97F4A7C15ull + 1;
  for (auto& e : v) {
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    e = (1.0 + static_cast<double>(x >> 53) * 0x1p-53 * 63.0) / 64.0;
  }
  return v;
}

// The block rows of bas4d_box_block (one-entry cache; built in ~2 s).
const mlsr::BlockAbstraction* bas4d_blocks(benchmark::State& state) {
  static std::unique_ptr<mlsr::BlockAbstraction> cached;
  if (cached) return cached.get();
  const auto problem = load(state, "benchmarks/bas4d_box_block");
  if (!problem) return nullptr;
  const mlsr::LinearModel model = mlsr::make_linear_model(problem->model);
  const mlsr::Grid grid = mlsr::make_grid(*problem, model);
  const Eigen::MatrixXd inputs = mlsr::make_input_points(problem->input_space, problem->input_points);
  cached = std::make_unique<mlsr::BlockAbstraction>(mlsr::build_block_abstraction(
      model, grid, inputs, problem->truncation_tolerance, mlsr::default_memory_limit_bytes()));
  return cached.get();
}

void BM_BlockStage(benchmark::State& state) {
  const std::int64_t inner = state.range(0);
  const int threads = static_cast<int>(state.range(1));
  const mlsr::BlockAbstraction* blocks = bas4d_blocks(state);
  if (!blocks) return;
  const mlsr::TransitionMatrix& P = blocks->rows.back().transitions.front();
  const std::int64_t S = P.outerSize();
  const std::int64_t lines = std::max<std::int64_t>(1, 9800 / inner);
  const std::vector<double> source = test_values(lines * S * inner, 1);
  std::vector<double> target(source.size());
  Threads team(threads);
  const Roofline roof = measure_roofline(threads);
  std::int64_t done = 0;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = Clock::now();
    done += mlsr::block_stage(P, lines, inner, source.data(), target.data(), true);
    const double s = seconds_since(start);
    state.SetIterationTime(s);
    seconds += s;
    benchmark::DoNotOptimize(target.data());
  }
  const double calls = static_cast<double>(state.iterations());
  const double bytes = calls * 2.0 * static_cast<double>(source.size()) * sizeof(double);
  roofline_counters(state, roof, static_cast<double>(done), bytes, seconds);
  state.counters["states"] = static_cast<double>(S);
  state.counters["entries_per_row"] = static_cast<double>(P.nonZeros()) / static_cast<double>(S);
  state.counters["lines"] = static_cast<double>(lines);
  state.counters["threads"] = threads;
}

void BM_SeparableSweep(benchmark::State& state, const std::string& name) {
  const int threads = static_cast<int>(state.range(0));
  const auto p = prepared(state, name);
  if (!p) return;
  const auto b = built(state, *p, mlsr::AbstractionMethod::separable);
  if (!b) return;
  const mlsr::SeparableAbstraction& s = b->separable;
  const int K = p->value_vectors();
  const std::int64_t n = s.num_cells * K;
  std::vector<double> values[2] = {test_values(n, 2), test_values(n, 3)};
  for (auto& v : values)
    for (std::int64_t c = 0; c < s.num_cells; ++c)
      if (!s.inside[static_cast<size_t>(c)]) std::fill_n(v.begin() + c * K, K, 0.0);
  std::vector<double> out(static_cast<size_t>(s.workspace_cells * K)), scratch(out.size());
  Threads team(threads);
  const Roofline roof = measure_roofline(threads);
  double seconds = 0.0;
  int which = 0;
  for (auto _ : state) {
    const auto start = Clock::now();
    for (int u = 0; u < s.num_inputs(); ++u) s.expectation(u, values[which].data(), K, out.data(), scratch.data());
    const double t = seconds_since(start);
    state.SetIterationTime(t);
    seconds += t;
    which ^= 1;
    benchmark::DoNotOptimize(out.data());
  }
  const double calls = static_cast<double>(state.iterations());
  // Axis passes per sweep: the shared stages n−1 … 1 once per stage group, stage 0 per input.
  const int groups = s.share_stages ? s.num_stage_groups : s.num_inputs();
  const double passes = static_cast<double>(s.num_inputs() + (s.state_dim - 1) * groups);
  const double bytes = calls * passes * 2.0 * static_cast<double>(n) * sizeof(double);
  roofline_counters(state, roof, calls * s.sweep_multiply_adds(K), bytes, seconds);
  size_counters(state, *p);
  state.counters["threads"] = threads;
}

// The snapped stages' terms and arrays (the loop bounds of SnappedAbstraction::convolve).
struct SnappedWork {
  double multiply_adds = 0.0, bytes = 0.0;
};

SnappedWork snapped_work(const mlsr::SnappedAbstraction& s, int K) {
  SnappedWork w;
  double inner = K;
  for (int d = s.state_dim - 1; d >= 0; --d) {
    double outer = 1.0;
    for (int e = 0; e < d; ++e) outer *= s.cells[static_cast<size_t>(e)];
    const int length = s.cells[static_cast<size_t>(d)], extended = s.extended_cells[static_cast<size_t>(d)];
    const int h = s.halo[static_cast<size_t>(d)], start = s.extended_first[static_cast<size_t>(d)];
    double terms = 0.0;
    for (int e = 0; e < extended; ++e) {
      const int t = start + e;
      terms += std::max(0, std::min(length - 1, t + h) - std::max(0, t - h) + 1);
    }
    w.multiply_adds += outer * inner * terms;
    w.bytes += outer * inner * (length + extended) * sizeof(double);
    inner *= extended;
  }
  return w;
}

void BM_SnappedConvolve(benchmark::State& state, const std::string& name) {
  const int threads = static_cast<int>(state.range(0));
  const auto p = prepared(state, name);
  if (!p) return;
  const auto b = built(state, *p, mlsr::AbstractionMethod::snapped);
  if (!b) return;
  const mlsr::SnappedAbstraction& s = b->snapped;
  const int K = p->value_vectors();
  std::vector<double> values = test_values(s.num_cells * K, 4);
  for (std::int64_t c = 0; c < s.num_cells; ++c)
    if (!s.inside[static_cast<size_t>(c)]) std::fill_n(values.begin() + c * K, K, 0.0);
  std::vector<double> out(static_cast<size_t>(s.workspace_cells * K)), scratch(out.size());
  Threads team(threads);
  const Roofline roof = measure_roofline(threads);
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = Clock::now();
    s.convolve(values.data(), K, out.data(), scratch.data());
    const double t = seconds_since(start);
    state.SetIterationTime(t);
    seconds += t;
    benchmark::DoNotOptimize(out.data());
  }
  const double calls = static_cast<double>(state.iterations());
  const SnappedWork w = snapped_work(s, K);
  roofline_counters(state, roof, calls * w.multiply_adds, calls * w.bytes, seconds);
  size_counters(state, *p);
  state.counters["threads"] = threads;
}

mlsr::Problem exact_problem() {
  mlsr::Problem problem = mlsr::load_problem(problem_path("carpark2d"));
  problem.cells = {68, 68};
  problem.truncation_tolerance = 1e-6;
  return problem;
}

void BM_ExactSweep(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  static std::shared_ptr<const Prepared> p;
  static std::shared_ptr<Built> b;
  if (!p) {
    p = prepare_problem("carpark2d_68", exact_problem());
    b = std::make_shared<Built>();
    build_into(*b, *p, mlsr::AbstractionMethod::exact);
  }
  Threads team(threads);
  const Roofline roof = measure_roofline(threads);
  const Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(p->problem.num_layers(), p->problem.num_layers());
  mlsr::RobustDpSettings settings;
  settings.tolerance = 0.0;
  settings.max_iterations = 1;
  settings.adaptive_threads = false;
  settings.upper_bound = false;
  settings.policy_steps = false;
  mlsr::RobustDpResult last;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = Clock::now();
    last = mlsr::robust_dynamic_program(b->exact, p->dfa, p->successors, delta, p->layers, settings);
    const double t = seconds_since(start);
    state.SetIterationTime(t);
    seconds += t;
    benchmark::DoNotOptimize(last.value.data());
  }
  const double calls = static_cast<double>(state.iterations());
  const SweepBytes bytes = exact_sweep_bytes(b->exact, last);
  // Phase 1 only: bytes.phase1 is 12 B per entry and 8 B per row; each entry meets LA values.
  std::int64_t rows = 0, entries = 0;
  for (std::int64_t cell = 0; cell < last.num_cells; ++cell) {
    bool any = false;
    for (int i = 0; i < last.num_layers && !any; ++i)
      for (int q = 0; q < last.num_states && !any; ++q) any = last.input[static_cast<size_t>(last.index(i, q, cell))] >= 0;
    if (!any) continue;
    for (const auto& P : b->exact.transitions) {
      ++rows;
      entries += P.outerIndexPtr()[cell + 1] - P.outerIndexPtr()[cell];
    }
  }
  const double LA = p->value_vectors();
  roofline_counters(state, roof, calls * static_cast<double>(entries) * LA, calls * static_cast<double>(bytes.phase1),
                    seconds);
  size_counters(state, *p);
  state.counters["stored_entries"] = static_cast<double>(b->stored_entries);
  state.counters["rows"] = static_cast<double>(rows);
  state.counters["threads"] = threads;
}

[[maybe_unused]] const bool registered = [] {
  for (std::int64_t inner : {1, 2, 4, 7, 8, 16, 64, 9800})
    for (std::int64_t threads : {1, 2})
      benchmark::RegisterBenchmark("BM_BlockStage", BM_BlockStage)
          ->ArgNames({"inner", "threads"})
          ->Args({inner, threads})
          ->Unit(benchmark::kMillisecond)
          ->UseManualTime();
  for (const char* name : {"package_delivery_400", "carpark2d_200"})
    for (std::int64_t threads : {1, 2})
      benchmark::RegisterBenchmark((std::string("BM_SeparableSweep/") + name).c_str(), BM_SeparableSweep, name)
          ->ArgNames({"threads"})
          ->Arg(threads)
          ->Unit(benchmark::kMillisecond)
          ->UseManualTime();
  for (const char* name : {"package_delivery_400", "carpark2d_200"})
    for (std::int64_t threads : {1, 2})
      benchmark::RegisterBenchmark((std::string("BM_SnappedConvolve/") + name).c_str(), BM_SnappedConvolve, name)
          ->ArgNames({"threads"})
          ->Arg(threads)
          ->Unit(benchmark::kMillisecond)
          ->UseManualTime();
  for (std::int64_t threads : {1, 2})
    benchmark::RegisterBenchmark("BM_ExactSweep/cells:68", BM_ExactSweep)
        ->ArgNames({"threads"})
        ->Arg(threads)
        ->Unit(benchmark::kMillisecond)
        ->UseManualTime();
  return true;
}();

}  // namespace
