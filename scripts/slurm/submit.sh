#!/usr/bin/env bash
# Submit the dexfarm pipeline to SLURM: the object stage as one job array, the scene stage as a
# second array that starts only after every object task succeeded (--dependency=afterok), then
# one merge job that also validates the dataset.
#
#   scripts/slurm/submit.sh --shards 16 --out /shared/ds [--partition P] [--cpus 8] [--time 02:00:00]
#                           [--synth PATH] [--tasks 3,7] [--stages objects,scenes,merge] [-- SYNTH FLAGS…]
#
# --tasks I,J resubmits only those array tasks of the first stage in --stages (after a task was
# killed); the later stages are submitted in full and wait for it.
#
# Arrays are 0-based and every task gets `--shard-index $SLURM_ARRAY_TASK_ID --shard-count SHARDS`
# explicitly (so a resubmitted single task keeps its shard), and uses the CPUs SLURM gave it
# (synth reads SLURM_CPUS_PER_TASK). The
# output folder must be on a filesystem every node sees. Shards are written under fixed names
# via temporary files, so a task killed by SLURM (time limit, preemption, scancel) leaves no
# half-written shard; resubmitting (the whole pipeline, or --tasks I,J of a stage) redoes only
# the missing units. Exit code 3 of synth (finished, some items failed: see failures.jsonl) counts
# as success for the dependency chain.
# Prints the job ids: "objects=ID scenes=ID merge=ID".
set -euo pipefail

shards=4; out=""; partition=""; cpus=2; time_limit="01:00:00"; synth=""; tasks=""; stages="objects,scenes,merge"
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards="$2"; shift 2;;
    --out) out="$2"; shift 2;;
    --partition) partition="$2"; shift 2;;
    --cpus) cpus="$2"; shift 2;;
    --time) time_limit="$2"; shift 2;;
    --synth) synth="$2"; shift 2;;
    --tasks) tasks="$2"; shift 2;;
    --stages) stages="$2"; shift 2;;
    --) shift; extra=("$@"); break;;
    *) echo "submit.sh: unknown option $1 (see the header of $0)" >&2; exit 2;;
  esac
done
[ -n "$out" ] || { echo "submit.sh: --out DIR is required (a folder on the shared filesystem)" >&2; exit 2; }
if [ -z "$synth" ]; then
  synth="$(command -v synth || true)"
  [ -n "$synth" ] || synth="$(cd "$(dirname "$0")/../.." && pwd)/target/release/synth"
fi
[ -x "$synth" ] || { echo "submit.sh: no synth binary at $synth (cargo build --release, or --synth PATH)" >&2; exit 2; }
mkdir -p "$out/logs"
out="$(cd "$out" && pwd)"
full="0-$((shards - 1))"
# --tasks restricts the first stage submitted; the later stages always run every task (their
# units that are already complete are skipped in seconds)
first="${tasks:-$full}"

common=(--parsable --cpus-per-task="$cpus" --time="$time_limit" --chdir="$PWD")
[ -n "$partition" ] && common+=(--partition="$partition")
q() { printf '%q ' "$@"; }
flags="$(q "${extra[@]+"${extra[@]}"}")"
# synth's exit code 3 means "done, some items failed" (recorded in failures.jsonl): not a task failure
wrap() { echo "$(q "$synth") $flags --out $(q "$out") --shard-index \$SLURM_ARRAY_TASK_ID --shard-count $shards $1; rc=\$?; [ \$rc -eq 3 ] && rc=0; exit \$rc"; }

ids=(); dep=()
if [[ ",$stages," == *",objects,"* ]]; then
  jo=$(sbatch "${common[@]}" --job-name=dexfarm-objects --array="$first" --output="$out/logs/objects-%a.log" --wrap "$(wrap "--stage objects")")
  ids+=("objects=$jo"); dep=(--dependency="afterok:$jo"); first="$full"
fi
if [[ ",$stages," == *",scenes,"* ]]; then
  js=$(sbatch "${common[@]}" "${dep[@]+"${dep[@]}"}" --job-name=dexfarm-scenes --array="$first" --output="$out/logs/scenes-%a.log" --wrap "$(wrap "--stage scenes")")
  ids+=("scenes=$js"); dep=(--dependency="afterok:$js")
fi
if [[ ",$stages," == *",merge,"* ]]; then
  jm=$(sbatch "${common[@]}" "${dep[@]+"${dep[@]}"}" --job-name=dexfarm-merge --output="$out/logs/merge.log" --wrap "$(q "$synth") merge --out $(q "$out") && $(q "$synth") validate $(q "$out")")
  ids+=("merge=$jm")
fi
echo "${ids[*]}"
