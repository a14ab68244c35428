#!/usr/bin/env bash
# The unit and soundness suites under AddressSanitizer + UndefinedBehaviorSanitizer
# (MLSR_SANITIZE) in their own build folder (default build-sanitize); CI runs it after
# scripts/test.sh (.ci/run), and any finding fails the test that caused it, so CI too.
# Kept cheap (the old Debug -O1 -g build of everything took ~20 min on 2 cores): only the
# targets the two suites need (mlsr, mlsr_unit_tests, mlsr_soundness_tests; no Python
# module, no MPI) and -O1 with line tables only (-g1: the reports keep file:line). No unity
# build: the sources' anonymous namespaces reuse names (synth/relation/: text(),
# golden_iterations), which one translation unit refuses. No ccache on CI (a clean clone);
# a developer may set CMAKE_CXX_COMPILER_LAUNCHER=ccache in the environment.
# Warnings are not errors here: GCC 12 at -O1 with instrumentation reports
# -Wmaybe-uninitialized false positives (std::optional of Eigen types) that the Release
# build, which CI builds with -Werror, does not.
# Leaks: scripts/lsan.supp may name leaks inside the HDF5 library on its own error path, nothing broader.
# Usage: scripts/sanitize.sh [ctest arguments...]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
root=$(pwd)
build=${MLSR_SANITIZE_BUILD_DIR:-build-sanitize}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
  -DMLSR_SANITIZE=ON -DMLSR_PYTHON=OFF -DMLSR_MPI=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" --target mlsr mlsr_unit_tests mlsr_soundness_tests
cd "$build"
export ASAN_OPTIONS=abort_on_error=0:halt_on_error=1:detect_leaks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$root/scripts/lsan.supp:print_suppressions=0
# Left to the Release run (scripts/test.sh runs them there): the five longest numeric runs under
# the sanitizers (measured 2026-12-25, 2 cores: 268, 224, 129, 71 and 53 s), whose code paths
# shorter tests of the same suites cover — the horizon bound's hovering policy (the unit tests HorizonBound.*),
# package_delivery_200 (its _scaled twin), arch25_package_delivery (syscore_package_delivery),
# the car park's statistical power checks (CarparkSoundness.*). With them the whole pass took
# 37 min (14.5 build + 22.3 tests), too much for CI's 45. Also left: the tune command's run of the
# whole outer search under a wall-clock budget (10.5 s in Release; under the sanitizers the same
# budget covers a third of the variants), whose stages LayerSearch.* and LayerSearchRelations.* cover.
skip='HoveringPolicyIsJudgedByItsBoundWithinTheHorizon|SeparableSoundness.*/package_delivery_200 |arch25_package_delivery|CarparkSoundnessPower|LayerSearchRelations.TuneCommandWritesABoxProblemThatSynthReproduces'
ctest -L 'unit|soundness' -E "$skip" --output-on-failure --timeout 900 -j"$(nproc)" "$@"
