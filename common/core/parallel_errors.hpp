// Exceptions and OpenMP parallel regions. An exception must not leave a parallel
// region or a worksharing loop (the other threads would wait at its barrier
// forever), so each thread runs its work through capture(): the first exception
// any thread throws is kept as it was (an mlsr::Error keeps its kind and message,
// anything else its type), failed() lets the others skip their remaining
// iterations, and rethrow() after the region throws that first exception.
//
//   ParallelErrors errors;
//   #pragma omp parallel
//   {
//   #pragma omp for
//     for (...) {
//       if (errors.failed()) continue;
//       errors.capture([&] { ... });
//     }
//   }
//   errors.rethrow();
#pragma once

#include <atomic>
#include <exception>
#include <mutex>

namespace mlsr {

class ParallelErrors {
 public:
  template <typename Work>
  void capture(Work&& work) noexcept {
    try {
      work();
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!first_) first_ = std::current_exception();
      failed_.store(true, std::memory_order_relaxed);
    }
  }
  bool failed() const noexcept { return failed_.load(std::memory_order_relaxed); }
  void rethrow() const {
    if (first_) std::rethrow_exception(first_);
  }

 private:
  std::mutex mutex_;
  std::exception_ptr first_;
  std::atomic<bool> failed_{false};
};

}  // namespace mlsr
