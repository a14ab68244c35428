// The machine's two roofline limits, measured in the running program (bench_kernels.cpp):
//   fma_peak(threads): multiply-adds per second of a register-resident loop — per thread
//     12 independent vector accumulators acc = acc·a + b (enough chains to hide the FMA
//     latency on 2 FMA pipes), AVX-512 where the CPU has it, else AVX2+FMA, else scalar
//     fma(); the result is summed and handed to DoNotOptimize, so the loop cannot be folded.
//     Counted deterministically: iterations × accumulators × lanes per thread.
//   triad_bandwidth(threads): bytes per second of a[i] = b[i] + s·c[i] on three arrays of
//     80 MiB each (≫ the cache the 2 vCPUs see), STREAM's 24 bytes per element, best of
//     three passes after a warm-up (first touch by the same static schedule).
#pragma once

#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace mlsr_bench {

namespace peaks_detail {

constexpr int kChains = 12;

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx512f"), noinline)) inline double chains_avx512(std::int64_t iterations, double seed) {
  __m512d acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm512_set1_pd(seed + 1e-3 * c);
  const __m512d a = _mm512_set1_pd(0.999999), b = _mm512_set1_pd(1e-7);
  for (std::int64_t it = 0; it < iterations; ++it)
    for (int c = 0; c < kChains; ++c) acc[c] = _mm512_fmadd_pd(acc[c], a, b);
  __m512d sum = acc[0];
  for (int c = 1; c < kChains; ++c) sum = _mm512_add_pd(sum, acc[c]);
  double lanes[8];  // (not _mm512_reduce_add_pd: GCC 12 warns inside it)
  _mm512_storeu_pd(lanes, sum);
  return ((lanes[0] + lanes[1]) + (lanes[2] + lanes[3])) + ((lanes[4] + lanes[5]) + (lanes[6] + lanes[7]));
}

__attribute__((target("avx2,fma"), noinline)) inline double chains_avx2(std::int64_t iterations, double seed) {
  __m256d acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm256_set1_pd(seed + 1e-3 * c);
  const __m256d a = _mm256_set1_pd(0.999999), b = _mm256_set1_pd(1e-7);
  for (std::int64_t it = 0; it < iterations; ++it)
    for (int c = 0; c < kChains; ++c) acc[c] = _mm256_fmadd_pd(acc[c], a, b);
  __m256d sum = acc[0];
  for (int c = 1; c < kChains; ++c) sum = _mm256_add_pd(sum, acc[c]);
  double lanes[4];
  _mm256_storeu_pd(lanes, sum);
  return lanes[0] + lanes[1] + lanes[2] + lanes[3];
}
#endif

__attribute__((noinline)) inline double chains_scalar(std::int64_t iterations, double seed) {
  double acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = seed + 1e-3 * c;
  for (std::int64_t it = 0; it < iterations; ++it)
    for (int c = 0; c < kChains; ++c) acc[c] = std::fma(acc[c], 0.999999, 1e-7);
  double sum = 0.0;
  for (int c = 0; c < kChains; ++c) sum += acc[c];
  return sum;
}

// Lanes per accumulator of the widest path this CPU runs, and one run of it.
inline int vector_lanes() {
#if defined(__x86_64__) && defined(__GNUC__)
  if (__builtin_cpu_supports("avx512f")) return 8;
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return 4;
#endif
  return 1;
}

inline double run_chains(int lanes, std::int64_t iterations, double seed) {
#if defined(__x86_64__) && defined(__GNUC__)
  if (lanes == 8) return chains_avx512(iterations, seed);
  if (lanes == 4) return chains_avx2(iterations, seed);
#endif
  return chains_scalar(iterations, seed);
}

inline double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace peaks_detail

struct FmaPeak {
  double multiply_adds_per_second = 0.0;
  int lanes = 1;  // 8: AVX-512, 4: AVX2, 1: scalar
};

// Best of three timed passes of `iterations` per thread (2·10⁷: ~0.1 s at 2 threads).
inline FmaPeak fma_peak(int threads, std::int64_t iterations = 20'000'000) {
  using namespace peaks_detail;
  FmaPeak peak;
  peak.lanes = vector_lanes();
  double best = 1e300, sink = 0.0;
  for (int pass = 0; pass < 4; ++pass) {  // pass 0 is the warm-up (thread team, clocks)
    const auto start = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads) reduction(+ : sink)
    sink += run_chains(peak.lanes, iterations, 1.0 + omp_get_thread_num());
    if (pass > 0) best = std::min(best, peaks_detail::seconds_since(start));
  }
  benchmark::DoNotOptimize(sink);
  const double done = static_cast<double>(iterations) * kChains * peak.lanes * threads;
  peak.multiply_adds_per_second = done / best;
  return peak;
}

// Bytes per second of the triad (STREAM's count), best of three passes.
inline double triad_bandwidth(int threads, std::int64_t bytes_per_array = 80ll << 20) {
  const std::int64_t n = bytes_per_array / static_cast<std::int64_t>(sizeof(double));
  std::unique_ptr<double[]> a(new double[static_cast<size_t>(n)]), b(new double[static_cast<size_t>(n)]),
      c(new double[static_cast<size_t>(n)]);
  double* __restrict pa = a.get();
  double* __restrict pb = b.get();
  double* __restrict pc = c.get();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::int64_t i = 0; i < n; ++i) {
    pa[i] = 0.0;
    pb[i] = 1.0;
    pc[i] = 2.0;
  }
  double best = 1e300;
  for (int pass = 0; pass < 4; ++pass) {
    const auto start = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::int64_t i = 0; i < n; ++i) pa[i] = pb[i] + 3.0 * pc[i];
    benchmark::DoNotOptimize(pa);
    benchmark::ClobberMemory();
    if (pass > 0) best = std::min(best, peaks_detail::seconds_since(start));
  }
  return 24.0 * static_cast<double>(n) / best;
}

}  // namespace mlsr_bench
