#include "common/core/interruption.hpp"

#include "common/core/error.hpp"

namespace mlsr {
namespace {
// Per thread: two calls from two threads (Python threads) each install and remove their own.
thread_local InterruptionCheck installed_check = nullptr;
}  // namespace

void set_interruption_check(InterruptionCheck check) { installed_check = check; }

void check_interruption() {
  if (installed_check != nullptr && installed_check()) throw Error(interrupted_message);
}

}  // namespace mlsr
