#!/usr/bin/env bash
# The main job: installs the dependencies, builds mlsr and runs the paper's car-park
# study (SPEC §9) end to end with `mlsr run`: the four variants of
# experiments/carpark1d*.toml (layer 1 alone, layer 2 alone, bi-layered with the
# paper's fixed switching (14), bi-layered optimised) are synthesised and verified,
# and one folder receives the policies, the measurements, the figures (the paper's
# Fig. 4 comparison bounds.png, the switching strategies, the ε–δ trade-off, the
# verification charts) and report.md.
# Usage: scripts/carpark.sh [OUTPUT_DIR] [extra `mlsr run` options, e.g. --samples 500]
# (default out/carpark). Exit status 2 if a verification found a violated bound.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build=${MLSR_BUILD_DIR:-build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target mlsr
out=${1:-out/carpark}
shift || true
"$build/mlsr" info experiments/carpark1d.toml
"$build/mlsr" run experiments/carpark1d_layer1.toml experiments/carpark1d_layer2.toml \
  experiments/carpark1d_fixed.toml experiments/carpark1d.toml -o "$out" "$@"
echo "report: $out/report.md   headline figure: $out/bounds.png"
