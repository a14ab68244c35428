#!/usr/bin/env bash
# Runs every experiment with `mlsr run` into out/<name>/ (synthesis, verification,
# figures, report.md). Usage: experiments/run_all.sh [OUT_DIR] [extra `mlsr run` options]
# (default out; e.g. `experiments/run_all.sh out --samples 200` for a quick pass).
# Exit status 2 if any verification failed.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${MLSR_BUILD_DIR:-build}
mlsr="$build/mlsr"
[ -x "$mlsr" ] || { echo "run_all.sh: $mlsr not built (cmake -S . -B $build && cmake --build $build)" >&2; exit 1; }
out=${1:-out}
shift || true
status=0
run() {  # name, problem files...
  local name=$1
  shift
  echo "== $name"
  local start=$SECONDS
  "$mlsr" run "$@" -o "$out/$name" "${extra[@]}" || { rc=$?; [ $rc -eq 2 ] && status=2 || exit $rc; }
  echo "   $name: $((SECONDS - start)) s, report $out/$name/report.md"
}
extra=("$@")
run carpark experiments/carpark1d_layer1.toml experiments/carpark1d_layer2.toml experiments/carpark1d_fixed.toml \
  experiments/carpark1d.toml
run carpark2d experiments/carpark2d.toml experiments/carpark2d_layer2.toml
run package_delivery experiments/package_delivery.toml
exit $status
