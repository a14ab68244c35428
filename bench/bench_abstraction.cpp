// Time and memory of building the abstraction M̂ (SPEC §3, docs/abstraction-modes.md).
//
//   BM_Build/<problem>/<method>/threads:T   one abstraction of the given method
//       (exact | separable | snapped) from the prepared problem, T = 1, 2 threads, on
//       every problem of bench_common.hpp. Exact is skipped where its bound exceeds
//       MLSR_BENCH_EXACT_GIB (default 4 GiB), separable where A is not diagonal.
//   BM_Exact2DScaling/cells/threads      the exact 2-D car park (A = 0.9 I, B = 0.7 I,
//       C = Bw = I, X = [−10, 10]², 7×7 inputs, tolerance 1e-9) on cells×cells grids.
//
//   BM_SeparableSweep/<problem>/<old|new>/threads:T   one DP sweep's worth of separable
//       expectations (every input once, K = layers × active DFA states value vectors of
//       random values in [0, 1]), T = 1, 2 threads. "old" is the kernel before stage
//       sharing and the scaled per-axis tolerance (kept here, verbatim, on tables built
//       with both off); "new" is SeparableAbstraction::expectation on the default tables.
//       Counters: multiply_adds (per sweep, counted from the factor rows), factor_width
//       (mean kept factors per row per axis), stage_groups (inputs sharing stages n−1 … 1),
//       max_abs_diff_vs_old (largest |new − old| entry: ≤ the slacks plus the extra
//       truncated mass).
//
// Counters: the problem sizes (dim, cells, inputs, layers, dfa_states, active),
// stored_entries (transitions / factor entries / targets), table_MiB (stored
// tables), bound_MiB (the pre-allocation estimate of the method), threads, peak_MiB (VmHWM
// since the start of this benchmark). The label is the method.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "common/abstraction/weighted_rows.hpp"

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

// The separable kernel as it was before stage sharing (verbatim), for the old/new ratio.
void old_expectation(const mlsr::SeparableAbstraction& s, int input, const double* values, int K, double* out,
                     double* scratch) {
  const int n = s.state_dim;
  const std::int64_t N = s.num_cells;
  std::int64_t grid_cells = 1;
  for (int c : s.cells) grid_cells *= c;
  const std::int64_t row_cells = grid_cells / s.cells[0];
  const double* source = values;
  for (int stage = 0; stage < n; ++stage) {
    const int d = n - 1 - stage;
    double* target = (d % 2 == 0) ? out : scratch;
    const std::int64_t inner = s.strides[static_cast<size_t>(d)] * K;
    const int length = s.cells[static_cast<size_t>(d)];
    const std::int64_t per_row = static_cast<std::int64_t>(length) * s.strides[static_cast<size_t>(d)];
    const std::int64_t outer = d > 0 ? s.read_rows * row_cells / per_row : 1;
    const std::int64_t outputs = d > 0 ? length : s.slab_rows;
    const std::int64_t output_first = d > 0 ? 0 : s.first_row, source_first = d > 0 ? 0 : s.read_first_row;
    const std::int64_t base = s.row_base[static_cast<size_t>(input * n + d)];
    const std::int64_t tile = mlsr::weighted_rows_tile_for(inner, grid_cells / per_row);
    const std::int64_t tiles = (inner + tile - 1) / tile;
#pragma omp parallel for schedule(static) if (N * K >= s.parallel_threshold)
    for (std::int64_t b = 0; b < outer * tiles; ++b) {
      const std::int64_t o = b / tiles, start = (b % tiles) * tile;
      const std::int64_t length_here = std::min(tile, inner - start);
      for (std::int64_t k = 0; k < outputs; ++k) {
        const auto r = static_cast<size_t>(base + output_first + k);
        mlsr::weighted_rows(s.masses.data() + s.offset[r], s.count[r],
                            source + (o * length + (s.first[r] - source_first)) * inner + start, inner, length_here,
                            target + (o * outputs + k) * inner + start);
      }
    }
    source = target;
  }
  if (!s.all_inside)
    for (std::int64_t cell = 0; cell < N; ++cell)
      if (!s.inside[static_cast<size_t>(cell)]) std::fill(out + cell * K, out + (cell + 1) * K, 0.0);
}

// The mean number of kept factors per 1-D row.
double mean_factor_width(const mlsr::SeparableAbstraction& s) {
  const int n = s.state_dim;
  double rows = 0, terms = 0;
  for (int u = 0; u < s.num_inputs(); ++u)
    for (int d = 0; d < n; ++d)
      for (int k = 0; k < s.cells[static_cast<size_t>(d)]; ++k) {
        terms += s.count[static_cast<size_t>(s.row_base[static_cast<size_t>(u * n + d)] + k)];
        rows += 1;
      }
  return terms / rows;
}

void separable_sweep_benchmark(benchmark::State& state, const std::string& name, bool old_kernel, int threads) {
  reset_peak_rss();
  const auto p = prepared(state, name);
  if (!p) return;
  const std::string why = not_applicable(*p, mlsr::AbstractionMethod::separable);
  if (!why.empty()) {
    state.SkipWithError(why.c_str());
    return;
  }
  const double tol = p->problem.truncation_tolerance;
  const int K = p->value_vectors();
  mlsr::SeparableOptions options;
  if (old_kernel) options = mlsr::SeparableOptions{false, false};
  const mlsr::SeparableAbstraction s = mlsr::build_separable_abstraction(
      p->model, p->grid, p->inputs, tol, mlsr::default_memory_limit_bytes(), std::nullopt, options);
  std::vector<double> values(static_cast<size_t>(p->grid.num_cells * K));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (std::int64_t c = 0; c < p->grid.num_cells; ++c)
    for (int k = 0; k < K; ++k)
      values[static_cast<size_t>(c * K + k)] = p->grid.inside[static_cast<size_t>(c)] ? uniform(rng) : 0.0;
  std::vector<double> out(values.size()), scratch(values.size());
  Threads team(threads);
  double checksum = 0;
  for (auto _ : state) {
    for (int u = 0; u < s.num_inputs(); ++u) {
      if (old_kernel)
        old_expectation(s, u, values.data(), K, out.data(), scratch.data());
      else
        s.expectation(u, values.data(), K, out.data(), scratch.data());
      checksum += out[out.size() / 2];
    }
  }
  benchmark::DoNotOptimize(checksum);
  // The largest difference between the two kernels on the same values (new tables, new kernel
  // against old tables, old kernel): the extra truncation plus rounding.
  {
    const mlsr::SeparableAbstraction reference = mlsr::build_separable_abstraction(
        p->model, p->grid, p->inputs, tol, mlsr::default_memory_limit_bytes(), std::nullopt, {false, false});
    const mlsr::SeparableAbstraction fresh =
        mlsr::build_separable_abstraction(p->model, p->grid, p->inputs, tol, mlsr::default_memory_limit_bytes());
    std::vector<double> a(values.size()), b(values.size());
    double worst = 0;
    for (int u = 0; u < s.num_inputs(); ++u) {
      old_expectation(reference, u, values.data(), K, a.data(), scratch.data());
      fresh.expectation(u, values.data(), K, b.data(), scratch.data());
      for (size_t k = 0; k < a.size(); ++k) worst = std::max(worst, std::abs(a[k] - b[k]));
    }
    state.counters["max_abs_diff_vs_old"] = worst;
    state.counters["truncation_bound"] = s.max_truncation_bound;
  }
  size_counters(state, *p);
  state.counters["K"] = K;
  state.counters["multiply_adds"] = s.sweep_multiply_adds(K);
  state.counters["stage_groups"] = s.num_stage_groups;
  state.counters["factor_width"] = mean_factor_width(s);
  state.counters["table_MiB"] = mib(s.bytes());
  common_counters(state, threads);
  state.SetLabel(old_kernel ? "old" : "new");
}

[[maybe_unused]] const bool registered_sweeps = [] {
  for (const std::string& name : {std::string("package_delivery"), std::string("package_delivery_400")})
    for (const bool old_kernel : {true, false})
      for (int threads : {1, 2}) {
        const std::string id = "BM_SeparableSweep/" + name + "/" + (old_kernel ? "old" : "new") + "/threads:" +
                               std::to_string(threads);
        auto* b = benchmark::RegisterBenchmark(
            id.c_str(), [=](benchmark::State& state) { separable_sweep_benchmark(state, name, old_kernel, threads); });
        b->Unit(benchmark::kMillisecond)->UseRealTime();
        if (is_large(name)) b->Iterations(3);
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
