#include "common/core/interruption.hpp"

#include "common/core/error.hpp"

namespace mlsr {
namespace {
// Per thread: two calls from two threads (Python threads) each install and remove their own, and
// OpenMP's worker threads, which have none installed, never call a check.
thread_local InterruptionCheck installed_check = nullptr;
}  // namespace

void set_interruption_check(InterruptionCheck check) { installed_check = check; }

bool interruption_requested() { return installed_check != nullptr && installed_check(); }

void check_interruption() {
  if (interruption_requested()) throw Error(interrupted_message);
}

}  // namespace mlsr
