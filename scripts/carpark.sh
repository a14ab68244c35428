#!/usr/bin/env bash
# The main job: installs the dependencies, builds mlsr and runs the paper's
# car-park study end to end. Usage: scripts/carpark.sh [OUTPUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build=${MLSR_BUILD_DIR:-build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target mlsr
out=${1:-out/carpark}
mkdir -p "$out"
"$build/mlsr" info experiments/carpark1d.toml
