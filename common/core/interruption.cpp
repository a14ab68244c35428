#include "common/core/interruption.hpp"

#include <atomic>
#include <thread>

#include "common/core/error.hpp"

namespace mlsr {
namespace {
std::atomic<InterruptionCheck> installed_check{nullptr};
std::atomic<std::thread::id> check_thread{};
}  // namespace

void set_interruption_check(InterruptionCheck check) {
  check_thread.store(std::this_thread::get_id(), std::memory_order_relaxed);
  installed_check.store(check, std::memory_order_release);
}

bool interruption_requested() {
  const InterruptionCheck check = installed_check.load(std::memory_order_acquire);
  if (check == nullptr || std::this_thread::get_id() != check_thread.load(std::memory_order_relaxed)) return false;
  return check();
}

void check_interruption() {
  if (interruption_requested()) throw Error(interrupted_message);
}

}  // namespace mlsr
