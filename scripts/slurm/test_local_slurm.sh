#!/usr/bin/env bash
# Bring up a real single-node SLURM cluster on this machine (Debian's slurm-wlm and munge, as
# root), run the dexfarm pipeline through scripts/slurm/submit.sh with 4 shards on a small spec,
# and check:
#   A. the merged dataset has the same content as a single-process run with the same seed, and
#      `synth validate` passes;
#   B. an object task killed mid-way with scancel leaves no half-written shard, the dependent
#      stages do not start, and resubmitting that task (then the later stages) completes a
#      dataset identical to A;
#   C. chaos: tasks of every stage (objects, scenes, merge) killed at random moments (scancel,
#      or SIGKILL), the pipeline resubmitted until it completes: identical to A;
#   D. a requeued copy of an object task started while its first copy is still running on the
#      same units, and E. two scene tasks started at once with the same shard index: the
#      pipeline then completes identical to A.
# Installs what it needs, uses a private slurm.conf (SLURM_CONF) and state folder, and stops the
# daemons it started on exit. Prints the time taken and the merged row counts.
#   scripts/slurm/test_local_slurm.sh [SYNTH_BINARY]   (default: $CARGO_TARGET_DIR or target, release/synth; built if missing)
set -euo pipefail
cd "$(dirname "$0")/../.."
root="$PWD"
t0=$(date +%s)
say() { echo "[slurm-test $(( $(date +%s) - t0 ))s] $*"; }

if [ "$(id -u)" != 0 ]; then
  echo "test_local_slurm.sh: needs root (it installs slurm-wlm and munge and starts their daemons)" >&2
  exit 1
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq slurm-wlm munge >/dev/null
fi

synth="${1:-${CARGO_TARGET_DIR:-$root/target}/release/synth}"
if [ ! -x "$synth" ]; then
  say "building synth"
  cargo build --release --quiet --bin synth
fi

work="$(mktemp -d /tmp/dexfarm-slurm.XXXXXX)"
export SLURM_CONF="$work/slurm.conf"
pids=()
started_munged=""
cleanup() {
  set +e
  scancel --quiet -u root >/dev/null 2>&1
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  sleep 1
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  if [ -n "$started_munged" ]; then
    pkill -u munge -x munged 2>/dev/null
  fi
  [ -n "${KEEP_SLURM_TEST:-}" ] || rm -rf "$work"
}
trap cleanup EXIT

# munge: a key if the package did not make one, then the daemon as the munge user
if [ ! -s /etc/munge/munge.key ]; then
  mungekey --create --keyfile /etc/munge/munge.key 2>/dev/null || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
fi
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
mkdir -p /run/munge /var/log/munge /var/lib/munge && chown munge:munge /run/munge /var/log/munge /var/lib/munge
if ! munge -n >/dev/null 2>&1; then
  runuser -u munge -- /usr/sbin/munged --socket=/run/munge/munge.socket.2
  started_munged=1
  sleep 1
fi
munge -n | unmunge >/dev/null || { echo "munge does not work" >&2; exit 1; }

host="$(hostname -s)"
node="$(slurmd -C 2>/dev/null | head -1 | sed 's/ RealMemory=.*//')"
mkdir -p "$work/spool/ctld" "$work/spool/d" "$work/log"
cat > "$SLURM_CONF" <<CONF
ClusterName=dexfarm-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
KillWait=5
$node State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
say "starting slurmctld and slurmd on $host ($node)"
slurmctld -D -f "$SLURM_CONF" >"$work/log/ctld.out" 2>&1 & pids+=($!)
sleep 2
slurmd -D -f "$SLURM_CONF" >"$work/log/d.out" 2>&1 & pids+=($!)
for _ in $(seq 60); do
  if sinfo -h -o %T 2>/dev/null | grep -qE "idle|mixed"; then break; fi
  sleep 1
done
sinfo -h -o "%P %T %c" | grep -qE "idle|mixed" || { echo "the node never came up:"; cat "$work/log/"*; exit 1; }
say "cluster up: $(sinfo -h -o '%P %D %T %c CPUs')"

flags=(--spec "$root/scene_specs/ci.toml" --per-category 1 --iterations 1500 --cache-dir "$work/prep-cache" --quiet)
wait_jobs() { # wait until none of the given job ids is pending or running
  for _ in $(seq 900); do
    if [ -z "$(squeue -h -j "$1" -o %i 2>/dev/null)" ]; then return 0; fi
    sleep 1
  done
  echo "jobs $1 did not finish" >&2; squeue; return 1
}
digest() { (cd "$1" && find objects grasps scenes scene_grasps mcap meshes hands failures.jsonl README.md -type f | sort | xargs sha256sum); }
# every job of a submission (objects=ID scenes=ID merge=ID → ID,ID,ID)
job_ids() { echo "$1" | tr ' ' '\n' | cut -d= -f2 | paste -sd,; }
# cancel the jobs of $1 that wait on a dependency that can never be met (a killed task before them)
cancel_stuck() {
  local j
  for j in $(squeue -h -j "$1" -t PD -o "%i %r" 2>/dev/null | awk '$2 ~ /DependencyNeverSatisfied/ {print $1}'); do
    scancel "$j" 2>/dev/null || true
  done
}
# wait until the jobs of $1 are all gone, cancelling the ones stuck behind a killed task
drain() {
  for _ in $(seq 900); do
    [ -n "$(squeue -h -j "$1" -o %i 2>/dev/null)" ] || return 0
    cancel_stuck "$1"
    sleep 1
  done
  echo "jobs $1 did not finish" >&2; squeue; return 1
}
# block until array task $1 (ID_K) is RUNNING
until_running() {
  for _ in $(seq 900); do
    [ "$(squeue -h -j "$1" -o %T 2>/dev/null || true)" = RUNNING ] && return 0
    sleep 0.2
  done
  echo "$1 never ran" >&2; squeue; return 1
}

say "reference: one process"
"$synth" "${flags[@]}" --out "$work/ref" || [ $? -eq 3 ]

say "A: the pipeline as SLURM job arrays, 4 shards"
ids=$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/a" --synth "$synth" -- "${flags[@]}")
say "submitted $ids"
all=$(echo "$ids" | tr ' ' '\n' | cut -d= -f2 | paste -sd,)
wait_jobs "$all"
[ -f "$work/a/manifest.json" ] || { echo "A: no manifest"; cat "$work/a/logs/"*; exit 1; }
grep -q "valid" "$work/a/logs/merge.log" && ! grep -q INVALID "$work/a/logs/merge.log" || { echo "A: validation failed"; cat "$work/a/logs/merge.log"; exit 1; }
diff <(digest "$work/ref") <(digest "$work/a") || { echo "A: the SLURM dataset differs from the single-process one"; exit 1; }
say "A: identical to the single-process run; $(tail -2 "$work/a/logs/merge.log" | head -1)"

say "B: scancel object task 1 mid-way"
ids=$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/b" --synth "$synth" -- "${flags[@]}")
jo=$(echo "$ids" | tr ' ' '\n' | grep objects= | cut -d= -f2)
for _ in $(seq 600); do
  st=$(squeue -h -j "${jo}_1" -o %T 2>/dev/null || true)
  [ "$st" = RUNNING ] && break
  sleep 0.2
done
# soon after it starts: an object task of these flags runs a few seconds (1500 iterations; at 600,
# after session 9's speed-up, a task could finish within the second this used to wait)
sleep 0.5
scancel "${jo}_1"
say "cancelled ${jo}_1 (was $st)"
wait_jobs "$jo"
# the dependent stages can never start: remove them
rest=$(echo "$ids" | tr ' ' '\n' | grep -v objects= | cut -d= -f2 | paste -sd,)
sleep 2
squeue -h -j "$rest" -o "%i %T %r" || true
scancel $(echo "$rest" | tr , ' ')
wait_jobs "$rest"
[ ! -f "$work/b/manifest.json" ] || { echo "B: a manifest exists although a task was cancelled"; exit 1; }
# object units are named by their first object: count them against the reference run's
made=$(ls "$work/b/.dexfarm/units/" | grep -c '^objects-' || true)
planned=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['counts']['object_units'])" "$work/ref/manifest.json")
[ "$made" -lt "$planned" ] || { echo "B: all $planned object units are complete: the cancel came too late to show anything"; exit 1; }
# no half-written shard under its final name: every shard file is listed in a unit record
for f in $(cd "$work/b" && ls objects/*.parquet grasps/*.parquet 2>/dev/null); do
  grep -q "\"$f\"" "$work/b/.dexfarm/units/"*.json || { echo "B: $f is not in any unit record"; exit 1; }
done
say "B: $made of $planned object units made, no partial shard; merge refuses: $("$synth" merge --out "$work/b" 2>&1 | tail -1 | cut -c1-160)"
ids=$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/b" --synth "$synth" --tasks 1 -- "${flags[@]}")
say "resubmitted task 1 and the later stages: $ids"
all=$(echo "$ids" | tr ' ' '\n' | cut -d= -f2 | paste -sd,)
wait_jobs "$all"
[ -f "$work/b/manifest.json" ] || { echo "B: no manifest after resubmission"; cat "$work/b/logs/"*; exit 1; }
diff <(digest "$work/ref") <(digest "$work/b") || { echo "B: the resumed dataset differs"; exit 1; }
"$synth" validate "$work/b" | tail -1
rows=$(python3 -c "import json,sys; m=json.load(open(sys.argv[1])); print(', '.join(f'{k} {v}' for k, v in m['rows'].items()))" "$work/b/manifest.json")
say "B: identical to the single-process run; rows: $rows"

say "C: chaos: random kills in every stage, resubmitted until complete"
RANDOM=48  # the kills' draws (their moments still depend on the machine's timing)
kills=0; rounds=0; killed=""; hit=""
# kill task $4 of stage job $1 (of submission $2; stage $3) at a random moment of its first $5
# tenths of a second, or with $4 empty any running task of the job. The task is named because
# the release build's tasks are short (with these flags, on this 2-core machine: object tasks
# 1.4–3.5 s, task 1 the longest; scene tasks 0.1–1.3 s, task 1 the longest): a kill drawn over
# the whole array would often come after its victim ended.
kill_one() {
  local running victim how state r
  for _ in $(seq 3000); do
    if [ -n "$4" ]; then
      state=$(squeue -h -j "$1_$4" -o %T 2>/dev/null || true)
      [ "$state" = RUNNING ] && break
      # the task ran and ended between two looks (the other tasks may still be there)
      [ -n "$state" ] || [ -z "$(squeue -h -j "$1" -o %i 2>/dev/null)" ] || [ "$(squeue -h -j "$1" -t PD -o %i 2>/dev/null | grep -c "\[")" -gt 0 ] \
        || { killed="$killed $3:(ended before its kill)"; return 0; }
    else
      running=($(squeue -h -j "$1" -t R -o %i 2>/dev/null || true))
      [ "${#running[@]}" -gt 0 ] && break
    fi
    # gone: never ran (a task before it died) or ended between two looks
    [ -n "$(squeue -h -j "$1" -o %i 2>/dev/null)" ] || { killed="$killed $3:(ended before its kill)"; return 0; }
    cancel_stuck "$2"
    sleep 0.05
  done
  r=$((RANDOM % $5))
  sleep "$((r / 10)).$((r % 10))"
  if [ -n "$4" ]; then
    running=($(squeue -h -j "$1_$4" -t R -o %i 2>/dev/null || true))
  else
    running=($(squeue -h -j "$1" -t R -o %i 2>/dev/null || true))
  fi
  [ "${#running[@]}" -gt 0 ] || { killed="$killed $3:(ended before its kill)"; return 0; }
  victim="${running[$((RANDOM % ${#running[@]}))]}"
  if [ $((RANDOM % 2)) -eq 0 ]; then how=(-s KILL); else how=(); fi
  if scancel "${how[@]}" "$victim" 2>/dev/null; then
    kills=$((kills + 1)); killed="$killed $3:$victim(${how[*]:-TERM})"; hit="$hit $3"
  fi
}
# round 1 kills an object task, round 2 a scene task, round 3 the merge; later rounds finish
stage_of_round=(objects scenes merge)
for round in 1 2 3 4 5; do
  rounds=$round
  ids=$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/c" --synth "$synth" -- "${flags[@]}")
  all=$(job_ids "$ids")
  stage="${stage_of_round[$((round - 1))]:-}"
  if [ -n "$stage" ]; then
    # objects: task 1 within its first 1.5 s; scenes: task 1 within 0.6 s; the merge at once
    case $stage in objects) task=1 tenths=15 ;; scenes) task=1 tenths=6 ;; *) task="" tenths=1 ;; esac
    kill_one "$(echo "$ids" | tr ' ' '\n' | grep "^$stage=" | cut -d= -f2)" "$all" "$stage" "$task" "$tenths"
  fi
  drain "$all"
  [ -f "$work/c/manifest.json" ] && break
done
[ -f "$work/c/manifest.json" ] || { echo "C: no manifest after $rounds rounds"; tail -n 3 "$work/c/logs/"*; exit 1; }
for st in objects scenes; do
  [[ " $hit " == *" $st "* ]] || { echo "C: no $st task was killed ($killed): the kills came too late to show anything"; exit 1; }
done
diff <(digest "$work/ref") <(digest "$work/c") || { echo "C: the dataset after the kills differs"; exit 1; }
"$synth" validate "$work/c" | tail -1
say "C: $kills kills ($killed ), $rounds submissions: identical to the single-process run"

say "D: a second copy of object task 2 while the first is still running"
ids1=$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/d" --synth "$synth" --stages objects --tasks 2 -- "${flags[@]}")
j1=$(job_ids "$ids1")
until_running "${j1}_2"
sleep 0.3
ids2=$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/d" --synth "$synth" --stages objects --tasks 2 -- "${flags[@]}")
j2=$(job_ids "$ids2")
until_running "${j2}_2"
both=$(squeue -h -j "$j1,$j2" -t R -o %i | wc -l)
[ "$both" -eq 2 ] || say "D: note: the first copy ended before the second was seen running ($both running)"
wait_jobs "$j1,$j2"
say "D: both copies ended ($both ran at once); E: two scene tasks with shard index 3 at once"
jo=$(job_ids "$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/d" --synth "$synth" --stages objects -- "${flags[@]}")")
wait_jobs "$jo"
twin=$(sbatch --parsable --cpus-per-task=1 --chdir="$PWD" --job-name=dexfarm-twin --array=0-1 \
  --output="$work/d/logs/twin-%a.log" \
  --wrap "$(printf '%q ' "$synth" "${flags[@]}") --out $(printf '%q' "$work/d") --shard-index 3 --shard-count 4 --stage scenes; rc=\$?; [ \$rc -eq 3 ] && rc=0; exit \$rc")
wait_jobs "$twin"
for k in 0 1; do
  grep -qiE "error|panic" "$work/d/logs/twin-$k.log" && { echo "E: twin $k failed"; cat "$work/d/logs/twin-$k.log"; exit 1; }
done
all=$(job_ids "$(scripts/slurm/submit.sh --shards 4 --cpus 1 --out "$work/d" --synth "$synth" -- "${flags[@]}")")
wait_jobs "$all"
[ -f "$work/d/manifest.json" ] || { echo "D/E: no manifest"; cat "$work/d/logs/"*; exit 1; }
diff <(digest "$work/ref") <(digest "$work/d") || { echo "D/E: the dataset made with duplicate tasks differs"; exit 1; }
"$synth" validate "$work/d" | tail -1
say "D/E: identical to the single-process run"
say "PASS: SLURM pipeline (4 shards) = single process; a cancelled task resubmitted, random kills in every stage, duplicate tasks: all identical; rows: $rows"
