// The OpenMP thread count of one call (issue #36: a thread-safe library). The library never
// sets OpenMP's count (omp_set_num_threads); the caller's count travels down in the options
// (SynthesisOptions::threads, RobustDpSettings::threads, VerifyOptions::threads, the builders'
// `threads`) to each parallel region's num_threads clause, so two calls from two threads
// with different counts do not interfere. Input: the requested count, ≤ 0 for the default
// (omp_get_max_threads() of the calling thread: OMP_NUM_THREADS or the cores). Output: ≥ 1.
#pragma once

#include <omp.h>

namespace mlsr {

inline int thread_count(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

}  // namespace mlsr
