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
    kept = [i for i in ix if (d["q1"][i] or 0) >= 0.5]
    pen_kept = 1000 * sum(d["max_penetration_m"][i] for i in kept) / len(kept) if kept else float("nan")
    valid = [i for i in ix if d["valid"][i]]
    pen_valid = 1000 * sum(d["max_penetration_m"][i] for i in valid) / len(valid) if valid else float("nan")
    print(f"{hand:<9} {cat:<13} {len(ix):>4} {frac(ix, lambda i: (d['q1'][i] or 0) >= 0.5):>8.2f} {frac(ix, lambda i: d['q1'][i] == 1.0):>6.2f} "
          f"{len(valid) / len(ix):>6.2f} {e[len(e)//2]:>7.3f} {frac(ix, lambda i: d['e_dis_m'][i] < 0.005):>8.2f} {frac(ix, lambda i: d['epsilon'][i] > 0):>6.2f} "
          f"{1000 * sum(d['max_penetration_m'][i] for i in ix) / len(ix):>11.2f} {pen_kept:>11.2f} {pen_valid:>12.2f}")
n = len(d["object"])
print(f"\n{n} grasps in {seconds:.1f} s on {threads} threads: {n / seconds / threads:.2f} grasps/s per core, Q1 simulation included")
nv = sum(1 for v in d["valid"] if v)
print(f"{nv} of them valid (Q1 >= 0.5, penetration and self-penetration <= 1 mm, clear approach): {nv / seconds / threads:.2f} valid grasps/s per core")
for hand in sorted(set(d["hand"])):
    ix = [i for i in range(n) if d["hand"][i] == hand]
    if "approach_clear" in d:
        print(f"  {hand}: valid {frac(ix, lambda i: d['valid'][i]):.2f}, Q1 >= 0.5 {frac(ix, lambda i: (d['q1'][i] or 0) >= 0.5):.2f}, "
              f"self-penetration <= 1 mm {frac(ix, lambda i: d['self_penetration_m'][i] <= 0.001):.2f}, approach clear {frac(ix, lambda i: d['approach_clear'][i]):.2f}")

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
