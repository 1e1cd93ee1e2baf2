#!/usr/bin/env python3
"""MuJoCo beside our drop-settling (issue #29): settled five-object scenes per second, one thread.

    DEXFARM_BENCH_EXPORT_DROPS=/tmp/drops.json cargo bench --bench scenes -- 5
    python scripts/bench_settle_mujoco.py /tmp/drops.json [--scenes 80] [--seed 0]

The objects are the bench's (one built-in object per category), each as its convex parts (one
MuJoCo mesh geom per part, the hull of its vertices), density 500 kg/m³, friction 0.6, on a
1.0 × 0.8 × 0.05 m table whose top is z = 0, gravity 9.81 m/s². A scene drops 5 distinct
objects one at a time as `cargo bench --bench scenes` does (the default spec): a uniform random
orientation, x, y uniform in ±0.15 × ±0.12 m, the lowest point 1–5 cm above the table (or,
after 25 tries that overlap an object already there, above the pile); each drop runs until
every dropped object has been slower than 1 cm/s and 0.1 rad/s for 10 steps (the issue's
MuJoCo criterion) or 10 s have passed. Objects not dropped yet wait far above the table, held
still. Time step 1/240 s (the issue's), MuJoCo's defaults otherwise.

Rows: the settling's `mj_step` calls alone (without this script's Python between steps: the
hold and the calm test), settling alone, with the model's compilation (a scene's objects differ, so
each scene compiles its own model), and with one more second without the held objects (the
shape of our at-rest check) — our figure includes that second. Prints a table of medians over
repetitions of 16 scenes.
"""
import argparse
import json
import statistics
import time

import numpy as np

try:
    import mujoco
except ImportError as e:  # pragma: no cover
    raise SystemExit("bench_settle_mujoco.py needs `mujoco` (python -m pip install mujoco): " + str(e))

DT = 1.0 / 240.0
LIN, ANG, CALM = 0.01, 0.1, 10
CAP_S = 10.0
PARK_Z = 10.0


def model_xml(objs):
    assets, bodies = [], []
    for k, o in enumerate(objs):
        geoms = []
        for j, part in enumerate(o["parts"]):
            verts = " ".join(f"{c:.9g}" for v in part for c in v)
            assets.append(f'<mesh name="m{k}_{j}" vertex="{verts}"/>')
            geoms.append(f'<geom type="mesh" mesh="m{k}_{j}" density="500" friction="0.6 0.005 0.0001"/>')
        bodies.append(f'<body name="b{k}" pos="{2 * k} 0 {PARK_Z}"><freejoint/>{"".join(geoms)}</body>')
    return f"""<mujoco><option timestep="{DT}" gravity="0 0 -9.81"/>
<asset>{"".join(assets)}</asset>
<worldbody><geom type="box" size="0.5 0.4 0.025" pos="0 0 -0.025" friction="0.6 0.005 0.0001"/>{"".join(bodies)}</worldbody></mujoco>"""


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def rotate(q, v):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, q)
    return v @ m.reshape(3, 3).T


def scene(objs, rng, rest_s):
    t0 = time.perf_counter()
    m = mujoco.MjModel.from_xml_string(model_xml(objs))
    d = mujoco.MjData(m)
    t1 = time.perf_counter()
    verts = [np.concatenate([np.array(p) for p in o["parts"]]) for o in objs]
    parked = d.qpos.copy()
    steps = 0
    stepping = 0.0

    def hold(waiting):
        for k in waiting:
            d.qpos[7 * k:7 * k + 7] = parked[7 * k:7 * k + 7]
            d.qvel[6 * k:6 * k + 6] = 0.0

    for k in range(len(objs)):
        waiting = range(k + 1, len(objs))
        top = max([0.0] + [(rotate(d.qpos[7 * j + 3:7 * j + 7], verts[j]) + d.qpos[7 * j:7 * j + 3])[:, 2].max() for j in range(k)])
        for attempt in range(50):
            q = random_quat(rng)
            low = rotate(q, verts[k])[:, 2].min()
            base = 0.0 if attempt < 25 else top
            pos = [rng.uniform(-0.15, 0.15), rng.uniform(-0.12, 0.12), base + rng.uniform(0.01, 0.05) - low]
            d.qpos[7 * k:7 * k + 3] = pos
            d.qpos[7 * k + 3:7 * k + 7] = q
            d.qvel[6 * k:6 * k + 6] = 0.0
            mujoco.mj_forward(m, d)
            body = m.geom_bodyid
            if not any((body[c.geom1] == k + 1 or body[c.geom2] == k + 1) and c.dist < 0 for c in d.contact[:d.ncon]):
                break
        calm = 0
        for _ in range(int(CAP_S / DT)):
            ts = time.perf_counter()
            mujoco.mj_step(m, d)
            stepping += time.perf_counter() - ts
            hold(waiting)
            steps += 1
            v = d.qvel[:6 * (k + 1)].reshape(-1, 6)
            calm = calm + 1 if (np.linalg.norm(v[:, :3], axis=1).max() < LIN and np.linalg.norm(v[:, 3:], axis=1).max() < ANG) else 0
            if calm >= CALM:
                break
    t2 = time.perf_counter()
    for _ in range(int(round(rest_s / DT))):
        mujoco.mj_step(m, d)
        steps += 1
    t3 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2, steps, stepping


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("drops", help="the bench's export (DEXFARM_BENCH_EXPORT_DROPS)")
    ap.add_argument("--reps", type=int, default=5, help="repetitions of 16 scenes (default 5)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    objs = json.load(open(a.drops))
    rng = np.random.default_rng(a.seed)
    rows = {"settle, mj_step calls alone": [], "settle": [], "compile+settle": [], "compile+settle+1 s rest": []}
    steps = []
    for _ in range(a.reps):
        c = s = r = st = 0.0
        for _ in range(16):
            pick = rng.choice(len(objs), size=5, replace=False)
            tc, ts, tr, n, tst = scene([objs[i] for i in pick], rng, 1.0)
            c, s, r, st = c + tc, s + ts, r + tr, st + tst
            steps.append(n)
        rows["settle, mj_step calls alone"].append(st / 16)
        rows["settle"].append(s / 16)
        rows["compile+settle"].append((c + s) / 16)
        rows["compile+settle+1 s rest"].append((c + s + r) / 16)
    print(f"MuJoCo {mujoco.__version__}, one thread, median of {a.reps} × 16 scenes of 5 objects ({len(objs)} objects, {statistics.median(steps):.0f} steps per scene with the rest second)")
    print("| MuJoCo | ms/scene | scenes/s |")
    print("|---|---|---|")
    for k, v in rows.items():
        t = statistics.median(v)
        print(f"| {k} | {t * 1e3:.1f} | {1 / t:.1f} |")


if __name__ == "__main__":
    main()
