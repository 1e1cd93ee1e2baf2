#!/usr/bin/env bash
# Grasp-synthesis bench: K grasps per built-in object (N instances per category) for both
# hands, then the per-category table and the grasp-type mix.
# Usage: scripts/bench_grasps.sh [K] [N] [ITERATIONS] [TYPE MIX, e.g. pinch=0.3,tripod=0.2,power=0.5]
# (HANDS=dlr_hit2 bash scripts/bench_grasps.sh … times one hand alone; default both)
set -euo pipefail
cd "$(dirname "$0")/.."
k="${1:-8}"; n="${2:-1}"; it="${3:-2000}"; mix="${4:-}"; hands="${HANDS:-dlr_hit2,leap}"
types=(); if [ -n "$mix" ]; then types=(--grasp-types "$mix"); fi
out="$(mktemp -d)"
cargo build --release --quiet
threads="$(nproc)"
# objects come from the shared cache (warmed by a run without grasps), so the timing is the
# grasp stage: the object stage of the farm, no scenes
./target/release/synth --per-category "$n" --hands "$hands" --grasps-per-object 0 --stage objects --cache-dir output/cache/objects --out "$out/warm" --quiet
start=$(date +%s%N)
./target/release/synth --per-category "$n" --hands "$hands" --grasps-per-object "$k" --iterations "$it" "${types[@]}" --stage objects --cache-dir output/cache/objects --out "$out/run" --quiet || test $? -eq 3
end=$(date +%s%N)
py="${DEXFARM_PYTHON:-.venv/bin/python}"
"$py" scripts/bench_grasps.py "$out/run" "$(( (end - start) / 1000000 ))e-3" "$threads"
