#!/usr/bin/env bash
# The field's benchmark problems (experiments/benchmarks/*.toml, docs/benchmarks-field.md):
# for each one, `mlsr synth --json` (timed, with its peak memory from /usr/bin/time) and
# `mlsr verify --json` on the problem's [verify] initial states (x0 first), then one table
# in OUT/results.md, its JSON twin OUT/results.json, and the figure OUT/bound_vs_measured
# (.png, .svg: every verified initial state, bound against measured satisfaction with its
# Clopper–Pearson interval). A problem that cannot run (bas7d: singular noise) is listed
# with the reason mlsr gives.
# Usage: experiments/benchmarks.sh [OUT_DIR] [NAME ... | variants | arch25]   (default out/benchmarks, all)
# Environment: MLSR_BUILD_DIR (default build), MLSR_THREADS (default 2),
#   MLSR_SAMPLES (override the problems' verify samples).
# Exit status 2 if a verification found a violated bound.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${MLSR_BUILD_DIR:-build}
mlsr="$build/mlsr"
[ -x "$mlsr" ] || { echo "benchmarks.sh: $mlsr not built (cmake -S . -B $build && cmake --build $build)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "benchmarks.sh: /usr/bin/time missing (scripts/install-deps.sh installs it)" >&2; exit 1; }
out=${1:-out/benchmarks}
shift || true
threads=${MLSR_THREADS:-2}
mkdir -p "$out"

all=(bas4d bas4d_reduced bas7d bas7d_reduced integrator_chain_2 integrator_chain_3 syscore_carpark2d syscore_carpark2d_bilayer
     syscore_package_delivery syscore_package_delivery_bilayer)
# The relation-shape and interface variants (issue #24, docs/benchmarks-field.md, "Relation
# shapes"): not in the default list (bas4d_box_block alone takes 1–2 minutes); name them, or
# give the one name `variants` for all of them.
variants=(bas4d_box bas4d_box_block bas4d_reduced_box bas4d_reduced_box_band bas4d_reduced_box_grid integrator_chain_2_feedback
          integrator_chain_3_feedback integrator_chain_3_optimised syscore_carpark2d_feedback
          syscore_package_delivery_feedback bas4d_imdp_reading bas4d_imdp_reading_10)
# ARCH-COMP25's definitions as its benchmark package states them (docs/benchmarks-field.md);
# integrator_chain_2/3 are already the package's.
arch25=(arch25_cs1 arch25_cs1_fine arch25_package_delivery)
names=("$@")
[ ${#names[@]} -gt 0 ] || names=("${all[@]}")
if [ "${names[*]}" = "variants" ]; then names=("${variants[@]}"); fi
if [ "${names[*]}" = "arch25" ]; then names=("${arch25[@]}"); fi

machine="$(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GiB RAM, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u '+%F %H:%M UTC'), commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')"
echo "benchmarks: $machine" >&2
echo "$machine" > "$out/machine.txt"

status=0
for name in "${names[@]}"; do
  file="experiments/benchmarks/$name.toml"
  [ -f "$file" ] || { echo "benchmarks.sh: no $file" >&2; exit 1; }
  echo "== $name" >&2
  rm -f "$out/$name".{info.json,info.err,synth.json,synth.err,time,verify.json,verify.err,policy.h5}
  set +e
  "$mlsr" info "$file" --json > "$out/$name.info.json" 2> "$out/$name.info.err"
  echo $? > "$out/$name.info.rc"
  /usr/bin/time -f "%e %M" -o "$out/$name.time" \
    "$mlsr" synth "$file" -o "$out/$name.policy.h5" --threads "$threads" --json \
    > "$out/$name.synth.json" 2> "$out/$name.synth.err"
  rc=$?
  set -e
  echo $rc > "$out/$name.synth.rc"
  if [ $rc -ne 0 ]; then
    echo "   $name: synthesis refused (exit $rc): $(tail -n 1 "$out/$name.synth.err")" >&2
    continue
  fi
  samples=()
  [ -n "${MLSR_SAMPLES:-}" ] && samples=(--samples "$MLSR_SAMPLES")
  set +e
  "$mlsr" verify "$out/$name.policy.h5" --threads "$threads" --json "${samples[@]}" \
    > "$out/$name.verify.json" 2> "$out/$name.verify.err"
  rc=$?
  set -e
  echo $rc > "$out/$name.verify.rc"
  if [ $rc -eq 2 ]; then status=2; elif [ $rc -ne 0 ]; then echo "benchmarks.sh: verify $name failed (exit $rc)" >&2; exit $rc; fi
  echo "   $name: synthesis $(cut -d' ' -f1 "$out/$name.time") s, verification exit $rc" >&2
done

python3 experiments/benchmarks_table.py "$out" "${names[@]}"
if command -v gnuplot > /dev/null; then
  (cd "$out" && gnuplot bound_vs_measured.gp)
  echo "benchmarks: wrote $out/results.md, $out/results.json, $out/bound_vs_measured.{png,svg}" >&2
else
  echo "benchmarks: gnuplot missing; wrote $out/results.md and results.json only" >&2
fi
exit $status
