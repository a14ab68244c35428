#!/usr/bin/env bash
# Builds the Google Benchmark programs in bench/ and runs them all (not part of CI).
# Usage: scripts/bench.sh [benchmark arguments...]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
dpkg-query -W -f='${Status}' libbenchmark-dev 2>/dev/null | grep -q "install ok installed" ||
  { apt-get update -qq && apt-get install -y -qq libbenchmark-dev; }
build=${MLSR_BENCH_BUILD_DIR:-build-bench}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DMLSR_BUILD_BENCH=ON -DMLSR_BUILD_TESTS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)"
for b in "$build"/bench/bench_*; do
  [ -x "$b" ] || continue
  echo "== $(basename "$b")"
  "$b" --benchmark_counters_tabular=true "$@"
done
