#!/usr/bin/env bash
# The main job: installs the dependencies, builds mlsr and runs the paper's
# car-park study (SPEC §9): the four variants of experiments/carpark1d*.toml.
# Usage: scripts/carpark.sh [OUTPUT_DIR]   (default out/carpark)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build=${MLSR_BUILD_DIR:-build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target mlsr
out=${1:-out/carpark}
mkdir -p "$out"
"$build/mlsr" info experiments/carpark1d.toml
for variant in carpark1d_layer1 carpark1d_layer2 carpark1d_fixed carpark1d; do
  echo "== $variant"
  "$build/mlsr" synth "experiments/$variant.toml" -o "$out/$variant.h5"
done
