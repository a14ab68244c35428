// Shared set-up of the benchmark programs (docs/benchmarks.md): the problem
// catalogue, problem preparation (model, grid, inputs, DFA, ε-labels, layers),
// building one abstraction of a given method, and the size counters printed
// with every figure.
//
// Problems (experiments/<name>.toml): the small paper-scale ones and the large
// at-scale ones. A missing file is not an error: the benchmark reports
// "skipped: <path> missing" (state.SkipWithError) and the program goes on.
//
// Caches hold ONE entry each (the last problem / abstraction asked for):
// benchmarks are registered so that the runs of one problem are adjacent, so
// the 1- and 2-thread variants share a set-up while memory stays bounded.
#pragma once

#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/abstraction_choice.hpp"
#include "common/logic/dfa.hpp"
#include "common/logic/epsilon_labels.hpp"
#include "common/model/grid.hpp"
#include "common/core/memory.hpp"
#include "common/model/model.hpp"
#include "common/spec/problem.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"
#include "synth/dp/layer_structure.hpp"
#include "synth/dp/robust_dp.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr_bench {

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Small problems first (seconds), then the large at-scale ones (minutes).
inline const std::vector<std::string>& small_problems() {
  static const std::vector<std::string> names = {"carpark1d", "carpark2d", "package_delivery"};
  return names;
}
inline const std::vector<std::string>& large_problems() {
  static const std::vector<std::string> names = {"carpark2d_200", "package_delivery_400", "box3d_100"};
  return names;
}
inline std::vector<std::string> all_problems() {
  std::vector<std::string> names = small_problems();
  names.insert(names.end(), large_problems().begin(), large_problems().end());
  return names;
}
inline bool is_large(const std::string& name) {
  for (const auto& n : large_problems())
    if (n == name) return true;
  return false;
}

inline std::string problem_path(const std::string& name) {
  return std::string(MLSR_SOURCE_DIR) + "/experiments/" + name + ".toml";
}

inline const std::vector<mlsr::AbstractionMethod>& methods() {
  static const std::vector<mlsr::AbstractionMethod> m = {
      mlsr::AbstractionMethod::exact, mlsr::AbstractionMethod::separable, mlsr::AbstractionMethod::snapped};
  return m;
}

inline const char* method_name(mlsr::AbstractionMethod m) { return mlsr::abstraction_method_name(m); }

// Exact abstractions larger than this (the pre-allocation bound) are skipped:
// they would take minutes to build and most of the RAM. MLSR_BENCH_EXACT_GIB
// overrides it (default 4 GiB).
inline std::int64_t exact_cap_bytes() {
  double gib = 4.0;
  if (const char* s = std::getenv("MLSR_BENCH_EXACT_GIB")) gib = std::atof(s);
  return static_cast<std::int64_t>(gib * (1ll << 30));
}

inline double mib(std::int64_t bytes) { return static_cast<double>(bytes) / (1 << 20); }

// Resets the peak resident set size (VmHWM) of this process, so that the next
// peak_resident_bytes() is the peak since now (Linux ≥ 4.0; ignored elsewhere).
inline void reset_peak_rss() {
  std::ofstream clear("/proc/self/clear_refs");
  if (clear) clear << "5";
}

// Everything the abstraction and the DP need besides the abstraction itself.
struct Prepared {
  std::string name;
  mlsr::Problem problem;
  mlsr::LinearModel model;
  mlsr::Grid grid;
  Eigen::MatrixXd inputs;
  mlsr::Dfa dfa;
  std::vector<mlsr::EpsilonSuccessors> successors;
  mlsr::LayerStructure layers;
  int active_states = 0;
  double seconds = 0.0;  // preparation time (DFA, ε-labels, layers)

  int value_vectors() const { return problem.num_layers() * active_states; }
};

inline std::shared_ptr<const Prepared> prepare_problem(const std::string& name, const mlsr::Problem& problem) {
  const auto start = Clock::now();
  auto p = std::make_shared<Prepared>();
  p->name = name;
  p->problem = problem;
  p->model = mlsr::make_linear_model(problem.model);
  p->grid = mlsr::make_grid(problem, p->model);
  p->inputs = mlsr::make_input_points(problem.input_space, problem.input_points);
  p->dfa = mlsr::problem_dfa(problem);
  const Eigen::MatrixXd outputs = p->grid.centers() * p->model.C.transpose();
  for (const auto& layer : problem.layers)
    p->successors.push_back(mlsr::epsilon_successors(p->dfa, outputs, layer.epsilon, problem.regions));
  p->layers = mlsr::make_layer_structure(problem, p->model, p->grid, p->dfa);
  p->active_states = p->dfa.num_active();
  p->seconds = seconds_since(start);
  return p;
}

// The problem file `name` prepared (one-entry cache), or nullptr after
// state.SkipWithError when the file is missing or does not load.
inline std::shared_ptr<const Prepared> prepared(benchmark::State& state, const std::string& name) {
  static std::shared_ptr<const Prepared> cached;
  if (cached && cached->name == name) return cached;
  cached.reset();
  const std::string path = problem_path(name);
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("skipped: " + path + " missing").c_str());
    return nullptr;
  }
  try {
    cached = prepare_problem(name, mlsr::load_problem(path));
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("skipped: ") + e.what()).c_str());
    return nullptr;
  }
  return cached;
}

// The problem file itself (for benchmarks that call synthesize), or nullopt
// after state.SkipWithError.
inline std::optional<mlsr::Problem> load(benchmark::State& state, const std::string& name) {
  const std::string path = problem_path(name);
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("skipped: " + path + " missing").c_str());
    return std::nullopt;
  }
  try {
    return mlsr::load_problem(path);
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("skipped: ") + e.what()).c_str());
    return std::nullopt;
  }
}

// The pre-allocation estimate of the method's tables (snapped: with one
// K-vector convolution workspace).
inline std::int64_t estimated_bytes(const Prepared& p, mlsr::AbstractionMethod method) {
  const double tol = p.problem.truncation_tolerance;
  switch (method) {
    case mlsr::AbstractionMethod::exact:
      return mlsr::estimate_abstraction_size(p.grid, p.model, p.inputs.rows(), tol).bytes_bound;
    case mlsr::AbstractionMethod::separable:
      return mlsr::estimate_separable_bytes(p.grid, p.model, p.inputs.rows(), tol);
    default:
      return mlsr::estimate_snapped_bytes(p.grid, p.model, p.inputs.rows(), tol, p.value_vectors());
  }
}

// Why `method` cannot be benchmarked on this problem ("" when it can).
inline std::string not_applicable(const Prepared& p, mlsr::AbstractionMethod method) {
  const double tol = p.problem.truncation_tolerance;
  char line[256];
  switch (method) {
    case mlsr::AbstractionMethod::exact: {
      const mlsr::AbstractionSize size = mlsr::estimate_abstraction_size(p.grid, p.model, p.inputs.rows(), tol);
      if (size.bytes_bound > exact_cap_bytes()) {
        std::snprintf(line, sizeof line, "skipped: exact abstraction bound %.1f GiB > %.1f GiB (MLSR_BENCH_EXACT_GIB)",
                      static_cast<double>(size.bytes_bound) / (1ll << 30),
                      static_cast<double>(exact_cap_bytes()) / (1ll << 30));
        return line;
      }
      return "";
    }
    case mlsr::AbstractionMethod::separable:
      return mlsr::is_separable(p.model) ? "" : "skipped: separable needs a diagonal grid-frame A";
    default: {
      const std::int64_t bytes = mlsr::estimate_snapped_bytes(p.grid, p.model, p.inputs.rows(), tol, p.value_vectors());
      if (bytes > mlsr::default_memory_limit_bytes()) return "skipped: snapped abstraction does not fit in memory";
      return "";
    }
  }
}

// One abstraction of one method.
struct Built {
  std::string name;
  mlsr::AbstractionMethod method = mlsr::AbstractionMethod::exact;
  mlsr::Abstraction exact;
  mlsr::SeparableAbstraction separable;
  mlsr::SnappedAbstraction snapped;
  std::int64_t stored_entries = 0;  // transitions (exact), factor entries (separable), targets (snapped)
  std::int64_t bytes = 0;           // memory of the stored tables
  double seconds = 0.0;
};

inline std::int64_t exact_bytes(const mlsr::Abstraction& a) {
  std::int64_t b = 3 * a.num_cells() * a.num_inputs() * static_cast<std::int64_t>(sizeof(double));
  for (const auto& P : a.transitions)
    b += P.nonZeros() * static_cast<std::int64_t>(sizeof(double) + sizeof(std::int32_t)) +
         (P.outerSize() + 1) * static_cast<std::int64_t>(sizeof(std::int32_t));
  return b;
}

inline void build_into(Built& b, const Prepared& p, mlsr::AbstractionMethod method) {
  const double tol = p.problem.truncation_tolerance;
  const std::int64_t limit = mlsr::default_memory_limit_bytes();
  b.method = method;
  const auto start = Clock::now();
  switch (method) {
    case mlsr::AbstractionMethod::exact:
      b.exact = mlsr::build_abstraction(p.model, p.grid, p.inputs, tol, limit);
      b.stored_entries = b.exact.nonzeros();
      b.bytes = exact_bytes(b.exact);
      break;
    case mlsr::AbstractionMethod::separable:
      b.separable = mlsr::build_separable_abstraction(p.model, p.grid, p.inputs, tol, limit);
      b.stored_entries = b.separable.factor_entries();
      b.bytes = b.separable.bytes();
      break;
    default:
      b.snapped = mlsr::build_snapped_abstraction(p.model, p.grid, p.inputs, tol, limit);
      b.stored_entries = static_cast<std::int64_t>(b.snapped.target.size());
      b.bytes = b.snapped.bytes();
  }
  b.seconds = seconds_since(start);
}

// The abstraction of `method` for the prepared problem (one-entry cache), or
// nullptr after state.SkipWithError when the method does not apply.
inline std::shared_ptr<const Built> built(benchmark::State& state, const Prepared& p, mlsr::AbstractionMethod method) {
  static std::shared_ptr<Built> cached;
  const std::string key = p.name + "/" + method_name(method);
  if (cached && cached->name == key) return cached;
  cached.reset();  // free the previous one before building the next
  const std::string why = not_applicable(p, method);
  if (!why.empty()) {
    state.SkipWithError(why.c_str());
    return nullptr;
  }
  auto b = std::make_shared<Built>();
  b->name = key;
  try {
    build_into(*b, p, method);
  } catch (const std::exception& e) {
    state.SkipWithError((std::string("skipped: ") + e.what()).c_str());
    return nullptr;
  }
  cached = b;
  return cached;
}

// Bytes of the transition matrices that one exact DP call with
// max_iterations = 1 reads (synth/dp/sweep_exact.cpp): phase 1 reads,
// at every cell where some layer exists, the row of every input (values 8 B +
// column indices 4 B per entry, two row pointers of 4 B); phase 2 reads, per
// such cell, only the rows of the inputs that its stored choices use. The value
// arrays (N × L × A doubles) are not counted: they are small and stay in cache
// for the problems measured here. Derived from the result's choices: after one
// phase-1 sweep every present slot has a choice ≥ 0.
struct SweepBytes {
  std::int64_t phase1 = 0, phase2 = 0;
  std::int64_t total() const { return phase1 + phase2; }
};

inline SweepBytes exact_sweep_bytes(const mlsr::Abstraction& a, const mlsr::RobustDpResult& r) {
  SweepBytes bytes;
  constexpr std::int64_t entry = sizeof(double) + sizeof(std::int32_t), pointers = 2 * sizeof(std::int32_t);
  const int M = a.num_inputs();
  std::vector<std::uint8_t> used(static_cast<size_t>(M));
  for (std::int64_t cell = 0; cell < r.num_cells; ++cell) {
    std::fill(used.begin(), used.end(), 0);
    bool any = false;
    for (int i = 0; i < r.num_layers; ++i)
      for (int q = 0; q < r.num_states; ++q) {
        const std::int32_t u = r.input[static_cast<size_t>(r.index(i, q, cell))];
        if (u >= 0) {
          used[static_cast<size_t>(u)] = 1;
          any = true;
        }
      }
    if (!any) continue;
    for (int u = 0; u < M; ++u) {
      const auto& P = a.transitions[static_cast<size_t>(u)];
      const std::int64_t row = (P.outerIndexPtr()[cell + 1] - P.outerIndexPtr()[cell]) * entry + pointers;
      bytes.phase1 += row;
      if (used[static_cast<size_t>(u)]) bytes.phase2 += row;
    }
  }
  return bytes;
}

// Problem sizes, printed with every figure.
inline void size_counters(benchmark::State& state, const Prepared& p) {
  state.counters["dim"] = p.grid.dim();
  state.counters["cells"] = static_cast<double>(p.grid.num_cells);
  state.counters["inputs"] = static_cast<double>(p.inputs.rows());
  state.counters["layers"] = p.problem.num_layers();
  state.counters["dfa_states"] = p.dfa.num_states;
  state.counters["active"] = p.active_states;
}

inline void common_counters(benchmark::State& state, int threads) {
  state.counters["threads"] = threads;
  state.counters["peak_MiB"] = mib(mlsr::peak_resident_bytes());
}

// Sets the OpenMP thread count for one benchmark and restores it afterwards.
class Threads {
 public:
  explicit Threads(int n) : saved_(omp_get_max_threads()) { omp_set_num_threads(n); }
  ~Threads() { omp_set_num_threads(saved_); }
  Threads(const Threads&) = delete;
  Threads& operator=(const Threads&) = delete;

 private:
  int saved_;
};

}  // namespace mlsr_bench
