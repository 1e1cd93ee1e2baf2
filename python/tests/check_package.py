#!/usr/bin/env python3
"""Checks of the `dexfarm` Python package on a dataset (run by tests/it/python.rs on the
CI-spec dataset): the splits against the objects' and scenes' split columns, the joins against
the poses' composition, Hugging Face's `load_dataset` against the same splits, and the PyTorch
datasets in a DataLoader with two workers (every sample once per epoch, the same order for the
same seed). Prints `SKIP: …` for what it cannot import (torch, datasets) and exits non-zero on
the first failed check.

    python python/tests/check_package.py DIR [--example python/examples/train_scene_grasps.py]
"""
import os
import subprocess
import sys

import numpy as np

import dexfarm


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def compose(a, b):
    """Pose a · b, poses [x y z qw qx qy qz]."""
    qa = a[3:]
    t = np.concatenate([[0.0], b[:3]])
    rotated = quat_mul(quat_mul(qa, t), qa * np.array([1, -1, -1, -1]))[1:]
    return np.concatenate([a[:3] + rotated, quat_mul(qa, b[3:])])


def check_splits(ds):
    for by in ("split", "category_split"):
        side = ds.object_splits(by)
        assert set(side.values()) <= set(dexfarm.SPLITS), side
        seen = []
        for s in dexfarm.SPLITS:
            g = ds.grasps(s, by=by, columns=["grasp_id", "object_id"])
            assert all(side[o] == s for o in g.column("object_id").to_pylist()), (by, s)
            seen += g.column("grasp_id").to_pylist()
        every = ds.grasps(columns=["grasp_id"]).column("grasp_id").to_pylist()
        assert sorted(seen) == sorted(every), f"{by}: the splits' grasps are not the dataset's"
    scenes = ds.scenes(columns=["scene_id", "split"])
    scene_side = dict(zip(scenes.column("scene_id").to_pylist(), scenes.column("split").to_pylist()))
    n = 0
    for s in dexfarm.SPLITS:
        sg = ds.scene_grasps(s, columns=["scene_id"])
        assert all(scene_side[i] == s for i in sg.column("scene_id").to_pylist()), s
        n += sg.num_rows
    assert n == ds.rows("scene_grasps"), (n, ds.rows("scene_grasps"))
    test = ds.grasps("test").num_rows
    assert test > 0, "the CI dataset has test grasps"
    print(f"splits: grasps {[ds.grasps(s).num_rows for s in dexfarm.SPLITS]} (train, validation, test), "
          f"by category {[ds.grasps(s, by='category_split').num_rows for s in dexfarm.SPLITS]}, "
          f"scene grasps {[ds.scene_grasps(s).num_rows for s in dexfarm.SPLITS]}")


def check_join(ds):
    j = ds.scene_grasps_joined()
    assert j.num_rows == ds.rows("scene_grasps")
    scenes = {r["scene_id"]: r for r in ds.scenes(columns=["scene_id", "instance_object_id",
                                                          "instance_scene_from_object"]).to_pylist()}
    sg = j.to_pylist()
    worst = 0.0
    for r in sg:
        sc = scenes[r["scene_id"]]
        assert sc["instance_object_id"][r["instance"] - 1] == r["object_id"] == r["grasps.object_id"] \
            == r["objects.object_id"], r["grasp_id"]
        assert r["hand"] == r["grasps.hand"]
        want = compose(np.array(sc["instance_scene_from_object"][r["instance"] - 1]), np.array(r["grasps.object_from_wrist"]))
        got = np.array(r["scene_from_wrist"])
        if np.dot(want[3:], got[3:]) < 0:
            want[3:] = -want[3:]
        worst = max(worst, float(np.abs(want - got).max()))
    assert worst < 1e-9, f"scene_from_wrist ≠ scene_from_object · object_from_wrist by {worst}"
    print(f"join: {len(sg)} scene grasps → object grasp → object; scene_from_wrist = scene_from_object · "
          f"object_from_wrist within {worst:.1e}")


def check_hf(ds):
    try:
        import datasets
    except ImportError:
        print("SKIP: Hugging Face datasets is not installed (pip install './python[hf]')")
        return
    datasets.disable_progress_bars()
    for config, by in (("grasps", "split"), ("grasps_by_category", "category_split")):
        for s in dexfarm.SPLITS:
            want = sorted(ds.grasps(s, by=by, columns=["grasp_id"]).column("grasp_id").to_pylist())
            try:
                got = sorted(datasets.load_dataset(ds.root, config, split=s)["grasp_id"])
            except ValueError as e:  # a split without shards is not in the card
                assert not want and "split" in str(e).lower(), e
                got = []
            assert got == want, f"datasets.load_dataset({config!r}, split={s!r}): {len(got)} rows, want {len(want)}"
    sg = datasets.load_dataset(ds.root, "scene_grasps")
    for s, d in sg.items():
        assert d.num_rows == ds.scene_grasps(s).num_rows, s
    print(f"hugging face: load_dataset(DIR, 'grasps', split=…) gives each split's grasp ids (datasets {datasets.__version__})")


def check_torch(ds, example):
    try:
        import torch
        from torch.utils.data import DataLoader
    except ImportError:
        print("SKIP: torch is not installed (pip install './python[torch]'); the DataLoader checks and the example did not run")
        return
    import dexfarm.torch as dt

    hand = ds.hand_names[0]

    def keys(loader, fields):
        return [tuple(int(b[f][k]) for f in fields) for b in loader for k in range(len(b[fields[0]]))]

    for name, make, fields, table in (
        ("IterableGraspDataset", lambda seed: dt.IterableGraspDataset(ds, "train", hand=hand, seed=seed), ("grasp_id",),
         lambda: ds.grasps("train", columns=["grasp_id", "hand"])),
        ("IterableSceneGraspDataset", lambda seed: dt.IterableSceneGraspDataset(ds, "train", hand=hand, points=128, seed=seed),
         ("scene_id", "instance", "grasp_id"), lambda: ds.scene_grasps("train", columns=["scene_id", "instance", "grasp_id", "hand"])),
    ):
        t = table().to_pylist()
        want = sorted(tuple(r[f] for f in fields) for r in t if r["hand"] == hand)
        orders = []
        for seed in (7, 7):
            d = make(seed)
            got = keys(DataLoader(d, batch_size=5, num_workers=2), fields)
            assert sorted(got) == want, f"{name}: {len(got)} samples in an epoch, {len(set(got))} distinct, want {len(want)}"
            orders.append(got)
        assert orders[0] == orders[1], f"{name}: the same seed gave another order"
        d.set_epoch(1)
        again = keys(DataLoader(d, batch_size=5, num_workers=2), fields)
        assert sorted(again) == want
        print(f"torch: {name}: 2 workers, {len(want)} samples once each per epoch, the same order for the same seed "
              f"(epoch 1 {'another' if again != orders[0] else 'the same'} order)")
    g = dt.GraspDataset(ds, "test", hand=hand, maps=True)
    s = g[0]
    assert s["object_points"].shape == (ds.cloud_points, 3) and s["contact_semantic"].shape == (ds.cloud_points,)
    assert s["q"].dtype == torch.float32 and s["object_from_wrist"].shape == (7,)
    orders = [[int(x) for b in DataLoader(g, batch_size=3, shuffle=True, num_workers=2,
                                           generator=torch.Generator().manual_seed(3)) for x in b["grasp_id"]]
              for _ in range(2)]
    assert orders[0] == orders[1] and sorted(orders[0]) == sorted(set(orders[0])) and len(orders[0]) == len(g)
    sc = dt.SceneGraspDataset(ds, "train", hand=hand, points=64, frame="wrist")
    x = sc[0]
    assert x["cloud"].shape == (64, 3) and x["target"].dtype == torch.bool and int(x["label"]) in (0, 1, 2)
    # in the wrist frame, the cloud is the scene cloud moved by wrist_from_scene
    y = dt.SceneGraspDataset(ds, "train", hand=hand, points=64, frame="scene")[0]
    p = y["scene_from_wrist"].double().numpy()
    back = np.array([compose(p, np.concatenate([c, [1.0, 0, 0, 0]]))[:3] for c in x["cloud"].double().numpy()])
    assert np.abs(back - y["cloud"].double().numpy()).max() < 1e-5
    print(f"torch: GraspDataset (maps) and SceneGraspDataset (wrist frame) give tensors of docs/SCHEMA.md's shapes (torch {torch.__version__})")
    if example:
        out = subprocess.run([sys.executable, example, ds.root, "--epochs", "2"], capture_output=True, text=True,
                             env=dict(os.environ))
        assert out.returncode == 0, out.stderr
        print("example:", out.stdout.strip().replace("\n", " | "))


def main():
    root = sys.argv[1]
    example = sys.argv[sys.argv.index("--example") + 1] if "--example" in sys.argv else None
    ds = dexfarm.open(root)
    print(ds)
    try:
        dexfarm.open(os.path.join(root, "grasps"))
        raise AssertionError("a folder without a manifest opened")
    except dexfarm.DatasetError as e:
        assert "manifest.json" in str(e), e
    check_splits(ds)
    check_join(ds)
    check_hf(ds)
    check_torch(ds, example)
    print("check_package: all checks passed")


if __name__ == "__main__":
    main()
