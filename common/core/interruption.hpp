// A cooperative stop for long calls (the synthesis's sweeps, the verifier's trajectories):
// an embedding program — the Python module on Ctrl-C — installs a check, and the long loops
// call check_interruption() at points where stopping leaves nothing half-done (between DP
// sweeps, between trajectories; no file is open for writing there). When the check says
// stop, check_interruption throws Error(interrupted_message, bad_input) and the call
// unwinds like any other error: no policy or verification file is written.
//
// Without an installed check (the command line) check_interruption costs one thread-local
// load. The check is installed per thread and only consulted from the thread that installed
// it (OpenMP's thread 0 of a region started there is that thread; the other threads of a
// team have none), so two calls from two threads each keep their own and need no locking.
#pragma once

namespace mlsr {

// Returns true when the running call should stop. nullptr removes the check.
using InterruptionCheck = bool (*)();
void set_interruption_check(InterruptionCheck check);

inline constexpr const char* interrupted_message = "interrupted";

// Throws Error(interrupted_message) when the installed check asks to stop.
void check_interruption();

// Whether the installed check asks to stop now (false without one, or from another thread):
// for a caller that writes a checkpoint before it stops (synth/dp/dp_checkpoint.hpp).
bool interruption_requested();

}  // namespace mlsr
