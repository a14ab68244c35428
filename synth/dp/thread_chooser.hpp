// The thread count of each sweep of an iteration, chosen by measurement: the DP's sweeps
// (synth/dp/dp_run.cpp) and the progress optimisation's steps sweeps (synth/dp/progress_policy.cpp).
// Input: the most threads (omp_get_max_threads()); per sweep next() gives the count to run it
// with and record() takes the seconds it took. The values computed never depend on the count,
// only the time does.
#pragma once

#include <algorithm>

namespace mlsr {

// The thread count of each sweep, chosen by measurement (docs/solver.md): the values
// never depend on it, only the time does. With T > 1 threads available, sweeps 1–2 run
// with T, sweep 3 with 1; afterwards the faster of the two (by a running mean of the
// seconds per sweep) runs, and the other one is re-measured after 8 sweeps, then after
// 16, 32 and 64 while the winner stays (8 again when it changes). On a busy
// machine, where a team of T waits at every barrier for a descheduled thread, this falls
// back to 1 thread; on a quiet one it keeps T.
class ThreadChooser {
 public:
  explicit ThreadChooser(int most) : most_(std::max(1, most)) {}
  int next() {
    if (most_ == 1) return 1;
    ++sweep_;
    if (sweep_ <= 2) return most_;
    if (sweep_ == 3) return 1;
    const int best = mean_[0] <= mean_[1] ? 1 : most_;
    if (best != best_) {  // the winner changed: re-measure the other one soon again
      best_ = best;
      interval_ = 8;
      due_ = sweep_ + interval_;
    }
    if (sweep_ < due_) return best;
    // Re-measure the other count; each time the winner stays, wait twice as long (up to
    // 64 sweeps), so that a clear loser costs a few sweeps per run, not one in eight.
    interval_ = std::min(64, 2 * interval_);
    due_ = sweep_ + interval_;
    return best == 1 ? most_ : 1;
  }
  void record(int threads, double seconds) {
    if (most_ == 1 || sweep_ == 1) return;  // the first sweep pays for first touches
    double& m = mean_[threads == 1 ? 0 : 1];
    m = m < 0.0 ? seconds : 0.5 * (m + seconds);
  }

 private:
  int most_, sweep_ = 0;
  int best_ = 0, interval_ = 8, due_ = 0;  // the current winner, the re-measuring interval, the next re-measure
  double mean_[2] = {-1.0, -1.0};  // seconds per sweep with 1 and with most_ threads
};

}  // namespace mlsr
