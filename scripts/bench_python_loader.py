#!/usr/bin/env python3
"""How fast the Python package (python/) feeds a trainer, against the floor of any reader (the
Parquet decode itself) and the cost of a small training step: prints a table, medians of
--repeat runs.

    .venv/bin/python scripts/bench_python_loader.py DIR [--repeat 3]

Rows: pyarrow's read of every grasp shard with the maps (the decode a PyO3 wheel of the Rust
reader would also pay, in arrow-rs), the package's map-style GraspDataset built from them, an
epoch of IterableGraspDataset through a DataLoader (0 and 2 workers, batch 32), and a training
step of a PointNet-style model on the same batches (forward + backward, CPU).
"""
import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import pyarrow.parquet as pq  # noqa: E402
import torch  # noqa: E402
from torch import nn  # noqa: E402

import dexfarm  # noqa: E402
import dexfarm.torch as dt  # noqa: E402


def timed(f, repeat):
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        n = f()
        out.append((time.perf_counter() - t, n))
    s = statistics.median(t for t, _ in out)
    return s, out[0][1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    ds = dexfarm.open(a.dataset)
    hand = ds.hand_names[0]
    torch.set_num_threads(1)
    rows = []

    def raw():
        return sum(pq.read_table(f).num_rows for f in ds.shards("grasps"))
    rows.append(("pyarrow: read every grasp shard (all columns)", *timed(raw, a.repeat)))

    def mapstyle():
        return len(dt.GraspDataset(ds, "train", hand=hand, maps=True))
    rows.append(("GraspDataset(maps=True): build (train split)", *timed(mapstyle, a.repeat)))
    it = dt.IterableGraspDataset(ds, "train", hand=hand, maps=True)
    for workers in (0, 2):
        def epoch():
            return sum(len(b["grasp_id"]) for b in torch.utils.data.DataLoader(it, batch_size=32, num_workers=workers))
        rows.append((f"IterableGraspDataset(maps=True): an epoch, {workers} workers", *timed(epoch, a.repeat)))
    model = nn.Sequential(nn.Linear(4, 64), nn.ReLU(), nn.Linear(64, 128), nn.ReLU())
    head = nn.Linear(128, 1)
    opt = torch.optim.Adam(list(model.parameters()) + list(head.parameters()))
    batches = list(torch.utils.data.DataLoader(it, batch_size=32))

    def train():
        for b in batches:
            x = torch.cat([b["object_points"], b["contact_distance"].unsqueeze(-1)], -1)
            loss = nn.functional.binary_cross_entropy_with_logits(head(model(x).max(1).values).squeeze(-1), b["valid"].float())
            opt.zero_grad()
            loss.backward()
            opt.step()
        return sum(len(b["grasp_id"]) for b in batches)
    rows.append(("a PointNet-style training step on those batches (1 thread)", *timed(train, a.repeat)))
    print(f"{a.dataset}: {ds.rows('grasps')} grasps, N = {ds.cloud_points}; medians of {a.repeat} runs\n")
    print("| what | seconds | rows or samples | per second |\n|---|---|---|---|")
    for what, s, n in rows:
        print(f"| {what} | {s:.3f} | {n} | {n / s:,.0f} |")


if __name__ == "__main__":
    main()
