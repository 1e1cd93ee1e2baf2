#!/usr/bin/env python3
"""Load a dexfarm dataset with pyarrow and numpy (and a PyTorch Dataset when torch is installed).

    python3 scripts/load_dataset.py DIR        # prints a summary and one sample

    from load_dataset import DexfarmDataset
    ds = DexfarmDataset("output/latest")
    objects = ds.objects()                      # dict of numpy arrays: points (N_obj, 2048, 3) …
    for scene, grasps in ds.scenes():           # one scene shard in memory at a time
        ...
    sample = ds.scene_grasp_samples()[0]        # a scene grasp joined to its object grasp

Frames and units are those of docs/SCHEMA.md: metres, radians, poses [x y z qw qx qy qz].
Needs only pyarrow and numpy.
"""
import glob
import json
import os
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def _concat(files, columns=None):
    if not files:
        return None
    return pa.concat_tables([pq.read_table(f, columns=columns) for f in files])


def _fixed(col, *shape):
    """A fixed-size list column as a numpy array of shape (rows, *shape)."""
    arr = col.combine_chunks()
    while pa.types.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(-1, *shape)


def one_hot(contact_semantic, classes=6):
    """Ω (..., N) uint8 → one-hot (..., N, 6) float32: 0 none, 1 thumb … 5 little."""
    return np.eye(classes, dtype=np.float32)[np.asarray(contact_semantic)]


class DexfarmDataset:
    """A dataset folder written by `synth`."""

    def __init__(self, root):
        self.root = root
        with open(os.path.join(root, "manifest.json")) as f:
            self.manifest = json.load(f)
        self.n_points = self.manifest["settings"]["db"]["cloud_points"]
        self._grasps = None

    def files(self, table):
        return sorted(glob.glob(os.path.join(self.root, table, f"{table}-*.parquet")))

    def hands(self):
        return pq.read_table(os.path.join(self.root, "hands", "hands.parquet")).to_pylist()

    def objects(self):
        t = _concat(self.files("objects"))
        return {
            "object_id": t.column("object_id").to_pylist(),
            "category": t.column("category").to_pylist(),
            "points": _fixed(t.column("points"), self.n_points, 3),
            "normals": _fixed(t.column("normals"), self.n_points, 3),
            "part_labels": _fixed(t.column("part_labels"), self.n_points),
        }

    def grasps(self, with_maps=False):
        """Object-level grasps; with_maps adds contact_semantic (G, N) and contact_distance (G, N)."""
        cols = ["grasp_id", "object_id", "hand", "object_from_wrist", "q", "q1", "epsilon", "grasp_type", "valid"]
        if with_maps:
            cols += ["contact_semantic", "contact_distance"]
        t = _concat(self.files("grasps"), cols)
        out = {c: t.column(c).to_pylist() for c in ["grasp_id", "object_id", "hand", "q", "grasp_type"]}
        out["object_from_wrist"] = _fixed(t.column("object_from_wrist"), 7)
        for c in ["q1", "epsilon", "valid"]:
            out[c] = t.column(c).to_numpy(zero_copy_only=False)
        if with_maps:
            out["contact_semantic"] = _fixed(t.column("contact_semantic"), self.n_points)
            out["contact_distance"] = _fixed(t.column("contact_distance"), self.n_points)
        return out

    def scenes(self):
        """Yield (scene rows, scene grasp table) shard by shard."""
        for sf, gf in zip(self.files("scenes"), self.files("scene_grasps")):
            yield pq.read_table(sf).to_pylist(), pq.read_table(gf)

    def scene_grasp_samples(self):
        """Every scene grasp joined to its object grasp (fine for small datasets)."""
        if self._grasps is None:
            g = self.grasps()
            self._grasps = {gid: i for i, gid in enumerate(g["grasp_id"])}
            self._g = g
        out = []
        for scenes, sg in self.scenes():
            by_id = {s["scene_id"]: s for s in scenes}
            for row in sg.to_pylist():
                i = self._grasps[row["grasp_id"]]
                out.append({
                    "scene_id": row["scene_id"],
                    "instance": row["instance"],
                    "scene_from_wrist": np.array(row["scene_from_wrist"]),
                    "q": np.array(self._g["q"][i]),
                    "q1": float(self._g["q1"][i]),
                    "class": row["class"],
                    "cloud": np.array(by_id[row["scene_id"]]["cloud_points"], dtype=np.float32),
                })
        return out


try:
    import torch

    class SceneGraspTorchDataset(torch.utils.data.Dataset):
        """PyTorch view of the scene grasps: (cloud points, wrist pose, joints, class)."""

        def __init__(self, root):
            self.samples = DexfarmDataset(root).scene_grasp_samples()

        def __len__(self):
            return len(self.samples)

        def __getitem__(self, i):
            s = self.samples[i]
            return torch.from_numpy(s["cloud"]), torch.from_numpy(s["scene_from_wrist"]), torch.from_numpy(s["q"]), s["class"]
except ImportError:
    pass


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "output/latest"
    ds = DexfarmDataset(root)
    o = ds.objects()
    g = ds.grasps(with_maps=True)
    samples = ds.scene_grasp_samples()
    classes = np.bincount([s["class"] for s in samples], minlength=3) if samples else np.zeros(3, int)
    print(f"{root}: {len(o['object_id'])} objects, points {o['points'].shape}, {len(g['grasp_id'])} grasps "
          f"(Q1 ≥ 0.5: {float(np.mean(g['q1'] >= 0.5)) if len(g['q1']) else 0:.2f}), {len(samples)} scene grasps, classes {classes.tolist()}")
    print(f"hands: {[h['hand'] for h in ds.hands()]}; contact_semantic {g['contact_semantic'].shape}, one-hot {one_hot(g['contact_semantic']).shape}")


if __name__ == "__main__":
    main()
