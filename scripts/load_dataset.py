#!/usr/bin/env python3
"""Print a summary of a dexfarm dataset with the `dexfarm` Python package (python/).

    python3 -m venv .venv && .venv/bin/pip install './python[torch]'
    .venv/bin/python scripts/load_dataset.py output/latest

Without an installed package it reads the one in the repository (python/), which needs only
pyarrow and numpy. The package itself: `import dexfarm; ds = dexfarm.open(DIR)`, see
python/README.md.
"""
import os
import sys

try:
    import dexfarm
except ImportError:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
    import dexfarm

import numpy as np


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "output/latest"
    ds = dexfarm.open(root)
    o = ds.objects(columns=["object_id", "points"])
    g = ds.grasps(columns=["grasp_id", "q1", "contact_semantic"])
    sg = ds.scene_grasps(columns=["class"])
    q1 = g.column("q1").to_numpy(zero_copy_only=False)
    simulated = q1[~np.isnan(q1)]
    classes = np.bincount(sg.column("class").to_numpy(zero_copy_only=False), minlength=3) if sg.num_rows else np.zeros(3, int)
    points = dexfarm.fixed(o.column("points"), ds.cloud_points, 3)
    maps = dexfarm.fixed(g.column("contact_semantic"), ds.cloud_points)
    print(f"{root}: {o.num_rows} objects, points {points.shape}, {g.num_rows} grasps "
          f"(Q1 ≥ 0.5: {float(np.mean(simulated >= 0.5)) if len(simulated) else 0:.2f} of the simulated), "
          f"{sg.num_rows} scene grasps, classes {classes.tolist()}")
    splits = {s: ds.grasps(s, columns=['grasp_id']).num_rows for s in dexfarm.SPLITS}
    print(f"hands: {ds.hand_names}; contact_semantic {maps.shape}, one-hot {dexfarm.one_hot(maps).shape}; grasps by split {splits}")


if __name__ == "__main__":
    main()
