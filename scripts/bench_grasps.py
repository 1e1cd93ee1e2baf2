#!/usr/bin/env python3
"""Print the grasp-synthesis table (per category and overall) from a dataset's grasps.

Usage: python3 scripts/bench_grasps.py DATASET_DIR SECONDS THREADS
(SECONDS = wall time of the grasp stage, THREADS = threads it used; both printed by
`scripts/bench_grasps.sh`). Needs pyarrow (the test venv has it).
"""
import sys
from collections import defaultdict

import pyarrow.parquet as pq

import glob, os
import pyarrow as pa
root, seconds, threads = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
d = pa.concat_tables([pq.read_table(f) for f in sorted(glob.glob(os.path.join(root, "grasps", "grasps-*.parquet")))]).to_pydict()
objs = pa.concat_tables([pq.read_table(f, columns=["object_id", "category"]) for f in sorted(glob.glob(os.path.join(root, "objects", "objects-*.parquet")))]).to_pydict()
cat_of = dict(zip(objs["object_id"], objs["category"]))
d["object"] = d["object_id"]
d["category"] = [cat_of[o] for o in d["object_id"]]
d["max_penetration_m"] = d["penetration_m"]
d["e_dis_m"] = d["e_dis"]
rows = defaultdict(list)
for i in range(len(d["object"])):
    rows[(d["hand"][i], d["category"][i])].append(i)
    rows[(d["hand"][i], "ALL")].append(i)


def frac(ix, f):
    return sum(1 for i in ix if f(i)) / len(ix)


print(f"{'hand':<9} {'category':<13} {'n':>4} {'Q1>=0.5':>8} {'Q1=1':>6} {'valid':>6} {'E med':>7} {'dis<5mm':>8} {'eps>0':>6} {'pen mean mm':>11} {'pen Q1ok mm':>11} {'pen valid mm':>12}")
for (hand, cat), ix in sorted(rows.items(), key=lambda kv: (kv[0][0], kv[0][1] == "ALL", kv[0][1])):
    e = sorted(d["energy"][i] for i in ix)
    kept = [i for i in ix if d["q1"][i] is not None and d["q1"][i] >= 0.5]
    pen_kept = 1000 * sum(d["max_penetration_m"][i] for i in kept) / len(kept) if kept else float("nan")
    valid = [i for i in ix if d["valid"][i]]
    pen_valid = 1000 * sum(d["max_penetration_m"][i] for i in valid) / len(valid) if valid else float("nan")
    print(f"{hand:<9} {cat:<13} {len(ix):>4} {frac(ix, lambda i: (d['q1'][i] or 0) >= 0.5):>8.2f} {frac(ix, lambda i: d['q1'][i] == 1.0):>6.2f} "
          f"{len(valid) / len(ix):>6.2f} {e[len(e)//2]:>7.3f} {frac(ix, lambda i: d['e_dis_m'][i] < 0.005):>8.2f} {frac(ix, lambda i: d['epsilon'][i] > 0):>6.2f} "
          f"{1000 * sum(d['max_penetration_m'][i] for i in ix) / len(ix):>11.2f} {pen_kept:>11.2f} {pen_valid:>12.2f}")
n = len(d["object"])
n_all = n
print(f"\n{n} grasps in {seconds:.1f} s on {threads} threads: {n / seconds / threads:.2f} grasps/s per core, Q1 simulation included")
nv = sum(1 for v in d["valid"] if v)
print(f"{nv} of them valid (Q1 >= 0.5, penetration and self-penetration <= 1 mm, clear approach): {nv / seconds / threads:.2f} valid grasps/s per core")
for hand in sorted(set(d["hand"])):
    ix = [i for i in range(n) if d["hand"][i] == hand]
    if "approach_clear" in d:
        print(f"  {hand}: valid {frac(ix, lambda i: d['valid'][i]):.2f}, Q1 >= 0.5 {frac(ix, lambda i: (d['q1'][i] or 0) >= 0.5):.2f}, "
              f"self-penetration <= 1 mm {frac(ix, lambda i: d['self_penetration_m'][i] <= 0.001):.2f}, approach clear {frac(ix, lambda i: d['approach_clear'][i]):.2f}")

# the yield diagnosis: where the grasps are lost, each counted at the first validity rule it
# fails, in the cascade's order (penetration, self-overlap, approach, then Q1 v2); eps = 0
# beside it (not a rule of validity: how many grasps lack force closure, and how many of those
# Q1 still passes)
print("\nyield diagnosis (fraction of grasps; each counted at its first failed rule, in this order)")
print("(with several attempts per grasp, of the grasps kept: the first valid attempt, or the last)")
print(f"{'hand':<9} {'category':<13} {'n':>4} {'pen>1mm':>8} {'self>1mm':>9} {'approach':>9} {'Q1<0.5':>7} {'valid':>6} | {'eps=0':>6} {'Q1ok|eps=0':>10} {'simulated':>9} {'attempts':>8}")
def first_failure(i):
    if d["max_penetration_m"][i] > 0.001:
        return "pen"
    if d["self_penetration_m"][i] > 0.001:
        return "self"
    if not d["approach_clear"][i]:
        return "approach"
    if not d["valid"][i]:
        return "q1"
    return "valid"
for (hand, cat), ix in sorted(rows.items(), key=lambda kv: (kv[0][0], kv[0][1] == "ALL", kv[0][1])):
    ff = [first_failure(i) for i in ix]
    f = lambda k: ff.count(k) / len(ix)
    e0 = [i for i in ix if d["epsilon"][i] <= 0]
    ok_e0 = sum(1 for i in e0 if (d["q1"][i] or 0) >= 0.5) / len(e0) if e0 else float("nan")
    sim = frac(ix, lambda i: d["q1_simulated"][i]) if "q1_simulated" in d else 1.0
    att = sum(d["attempts"][i] for i in ix) / len(ix) if "attempts" in d else 1.0
    print(f"{hand:<9} {cat:<13} {len(ix):>4} {f('pen'):>8.2f} {f('self'):>9.2f} {f('approach'):>9.2f} {f('q1'):>7.2f} {f('valid'):>6.2f} | {len(e0) / len(ix):>6.2f} {ok_e0:>10.2f} {sim:>9.2f} {att:>8.2f}")

# attempts: how many ran, and the valid grasps per attempt
if "attempts" in d:
    for hand in sorted(set(d["hand"])):
        ix = [i for i in range(n) if d["hand"][i] == hand]
        a = sum(d["attempts"][i] for i in ix)
        nv = sum(1 for i in ix if d["valid"][i])
        print(f"  {hand}: {a} attempts for {len(ix)} grasps ({a / len(ix):.2f} per grasp), {nv / a:.2f} valid grasps per attempt")

# time per stage of the grasp synthesis (CPU-seconds summed over threads, from the manifest)
import json
man = os.path.join(root, "manifest.json")
if os.path.exists(man):
    sec = json.load(open(man)).get("seconds", {})
    stages = [(k[len("objects.grasp_"):], v) for k, v in sec.items() if k.startswith("objects.grasp_")]
    total = sum(v for _, v in stages)
    if total > 0:
        print("\ntime per stage, CPU-seconds (share): " + ", ".join(f"{k} {v:.1f} ({100 * v / total:.0f} %)" for k, v in stages) + f"; per grasp {1000 * total / n:.0f} ms")

# grasp types: obtained mix, and per requested type when type-aware synthesis was asked for
from collections import Counter
for hand in sorted(set(d["hand"])):
    ix = [i for i in range(n) if d["hand"][i] == hand]
    got = Counter(d["grasp_type"][i] for i in ix)
    print(f"\n{hand}: obtained types " + ", ".join(f"{t} {got[t] / len(ix):.2f}" for t in ["pinch", "tripod", "precision", "power", "lateral", "other"]))
    req = Counter(d["requested_type"][i] for i in ix if d["requested_type"][i] is not None)
    if req:
        print(f"{hand}: requested types " + ", ".join(f"{t} {req[t] / len(ix):.2f}" for t in ["pinch", "tripod", "precision", "power", "lateral"]))
        for t in sorted(req):
            sub = [i for i in ix if d["requested_type"][i] == t]
            hit = sum(1 for i in sub if d["grasp_type"][i] == t) / len(sub)
            print(f"  requested {t:<9} n {len(sub):>3}: obtained as requested {hit:.2f}; valid {sum(1 for i in sub if d['valid'][i]) / len(sub):.2f}")
