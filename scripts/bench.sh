#!/usr/bin/env bash
# Builds the Google Benchmark programs in bench/ and runs them all (not part of CI).
# See docs/benchmarks.md.
#
# Usage: scripts/bench.sh [kernels] [FILTER] [benchmark arguments...]
#   kernels (first argument): only bench_kernels, the DP kernels against the FMA peak and the
#     triad measured in the same run (docs/benchmarks.md "Kernels"), e.g.
#     scripts/bench.sh kernels 'BlockStage'
#   FILTER (first argument, when it does not start with '-') is a regular expression
#   passed to every program as --benchmark_filter=FILTER, e.g.
#     scripts/bench.sh 'carpark2d/'            # everything on the 40×40 car park
#     scripts/bench.sh 'Triad|ExactSweepBandwidth'
#     scripts/bench.sh 'Synthesis/.*threads:2' --benchmark_repetitions=3
#   Programs in which nothing matches print "Failed to match any benchmarks" and are skipped.
# Environment: MLSR_BENCH_BUILD_DIR (default build-bench), MLSR_BENCH_PROGRAMS (space-
# separated program names, default every bench/*.cpp), MLSR_BENCH_EXACT_GIB (largest
# exact abstraction to build, default 4). JSON results land in $build/bench-results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
if ! dpkg-query -W -f='${Status}' libbenchmark-dev 2>/dev/null | grep -q "install ok installed"; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends libbenchmark-dev
fi

programs=${MLSR_BENCH_PROGRAMS:-$(for f in bench/bench_*.cpp; do basename "$f" .cpp; done | tr '\n' ' ')}
if [ "${1:-}" = "kernels" ]; then
  programs=bench_kernels
  shift
fi
args=()
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then
  args+=("--benchmark_filter=$1")
  shift
fi
args+=("$@")

build=${MLSR_BENCH_BUILD_DIR:-build-bench}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DMLSR_BUILD_BENCH=ON -DMLSR_BUILD_TESTS=OFF >/dev/null
# shellcheck disable=SC2086
cmake --build "$build" -j"$(nproc)" --target $programs
mkdir -p "$build/bench-results"

echo "== mlsr benchmarks, $(date -u '+%Y-%m-%d %H:%M:%S UTC')"
echo "   host $(hostname), nproc $(nproc), $(awk '/MemTotal/ {printf "%.1f GiB RAM", $2 / 1048576}' /proc/meminfo)," \
  "load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "   cpu $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')"
echo "   commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git diff --quiet HEAD 2>/dev/null || echo ' (modified)')"
for name in $programs; do
  b="$build/bench/$name"
  [ -x "$b" ] || { echo "bench.sh: $b missing" >&2; exit 1; }
  echo "== $name"
  "$b" --benchmark_counters_tabular=true --benchmark_out="$build/bench-results/$name.json" \
    --benchmark_out_format=json "${args[@]}"
done
