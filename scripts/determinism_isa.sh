#!/usr/bin/env bash
# Issue #32: do two builds for different instruction-set levels write the same bytes?
# Builds synth twice, with -C target-cpu=x86-64 (the baseline: SSE2 only) and with
# -C target-cpu=native (here AVX2/FMA), each in its own target folder, runs the same small job
# (the CI spec on one object per category, both hands) with each, and compares every data file
# (the manifest's sha256 list, timings left out). Exit 0 when all are equal; otherwise it lists
# the files that differ. Takes two full release builds (about 10 minutes each on 2 cores).
#   scripts/determinism_isa.sh [WORK_DIR]
set -euo pipefail
for a in "$@"; do
  case "$a" in -*) echo "usage: scripts/determinism_isa.sh [WORK_DIR]  (the lines at the top of this file say what it does)" >&2; exit 2 ;; esac
done
cd "$(dirname "$0")/.."
work="${1:-/tmp/dexfarm-isa}"
mkdir -p "$work"
for cpu in x86-64 native; do
  CARGO_TARGET_DIR="$work/target-$cpu" RUSTFLAGS="-C target-cpu=$cpu" cargo build --release --bin synth --quiet
  rm -rf "$work/out-$cpu"
  "$work/target-$cpu/release/synth" --spec scene_specs/ci.toml --per-category 1 --hands dlr_hit2,leap \
    --out "$work/out-$cpu" --cache-dir "$work/cache-$cpu" --quiet || [ $? -eq 3 ]
done
list() { python3 -c "import json,sys; m=json.load(open(sys.argv[1])); [print(f['path'], f['sha256']) for f in m['files']]" "$1/manifest.json"; }
if diff <(list "$work/out-x86-64") <(list "$work/out-native") > "$work/diff.txt"; then
  echo "determinism_isa: every file of the two builds is identical ($(list "$work/out-native" | wc -l) files)"
else
  echo "determinism_isa: files that differ between target-cpu=x86-64 and native:"
  grep '^>' "$work/diff.txt" | awk '{print "  " $2}'
  exit 1
fi
