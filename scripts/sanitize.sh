#!/usr/bin/env bash
# The unit suite under AddressSanitizer + UndefinedBehaviorSanitizer (MLSR_SANITIZE), in its
# own build directory (default build-sanitize). Not part of CI: the Debug -O1 instrumented
# build of every library and the unit tests takes ~20 min on 2 cores, which with the Release
# build and the suites would exceed CI's 20-minute budget; run it before merging changes to
# input handling, memory layout or parallel code. Warnings are not errors here: GCC 12 at
# -O1 with instrumentation reports -Wmaybe-uninitialized false positives (std::optional of
# Eigen types) that the Release build, which CI builds with -Werror, does not.
# Usage: scripts/sanitize.sh [ctest arguments...]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build=${MLSR_SANITIZE_BUILD_DIR:-build-sanitize}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
  -DMLSR_SANITIZE=ON ${MLSR_CMAKE_ARGS:-} >/dev/null
cmake --build "$build" -j"$(nproc)" --target mlsr mlsr_unit_tests
cd "$build"
# Leaks are reported too; any finding fails the test that caused it.
export ASAN_OPTIONS=abort_on_error=0:halt_on_error=1:detect_leaks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest -L unit --output-on-failure --timeout 900 -j"$(nproc)" "$@"
