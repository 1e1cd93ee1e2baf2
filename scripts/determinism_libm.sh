#!/usr/bin/env bash
# Issue #32: does the farm write the same bytes whichever code glibc picks for its libm?
# glibc chooses its sin/cos/exp/log/atan2/pow by the CPU (FMA versions where the CPU has FMA);
# GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA makes it take the code of a CPU without them, as on
# another machine. Runs one synth binary both ways on the CI-spec job (each preparing its objects
# afresh) and compares the datasets (scripts/compare_datasets.py). Exit 0 when identical.
#   scripts/determinism_libm.sh [SYNTH_BINARY] [WORK_DIR]
set -euo pipefail
for a in "$@"; do
  case "$a" in -*) echo "usage: scripts/determinism_libm.sh [SYNTH_BINARY] [WORK_DIR]  (the lines at the top of this file say what it does)" >&2; exit 2 ;; esac
done
cd "$(dirname "$0")/.."
bin="${1:-target/release/synth}"
work="${2:-/tmp/dexfarm-libm}"
py="${DEXFARM_PYTHON:-.venv/bin/python}"
mkdir -p "$work"
for mode in plain no-fma; do
  rm -rf "$work/out-$mode" "$work/cache-$mode"
  env $( [ $mode = no-fma ] && echo GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA ) \
    "$bin" --spec scene_specs/ci.toml --per-category 1 --hands dlr_hit2,leap \
    --out "$work/out-$mode" --cache-dir "$work/cache-$mode" --quiet || [ $? -eq 3 ]
done
"$py" scripts/compare_datasets.py "$work/out-plain" "$work/out-no-fma"
