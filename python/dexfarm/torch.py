"""PyTorch datasets over a dexfarm dataset (needs torch: `pip install './python[torch]'`).

Map-style (`GraspDataset`, `SceneGraspDataset`: the split in memory, use a DataLoader's
`shuffle` and `generator` for the order) and iterable (`IterableGraspDataset`,
`IterableSceneGraspDataset`: shard by shard; each DataLoader worker reads its own shards, every
sample once per epoch, the order a function of `seed` and the epoch set by `set_epoch`).

Samples are dicts of tensors in the frames of docs/SCHEMA.md:
- grasps: `object_points` (N, 3) float32, object frame, m; `object_from_wrist` (7,) float32
  [x y z qw qx qy qz]; `q` (dof,) float32, rad; `q1` float32; `valid` bool; `grasp_id` int64;
  with `maps=True` also `contact_semantic` (N,) int64 (0 none, 1 thumb … 5 little) and
  `contact_distance` (N,) float32.
- scene grasps: `cloud` (P, 3) float32, the scene's partial cloud resampled to P points
  (seeded by the scene id), in the scene frame or, with `frame="wrist"`, the wrist frame;
  `target` (P,) bool, the points of the grasped instance; `scene_from_wrist` (7,) float32;
  `q` (dof,) float32, rad (the object grasp's joints); `label` int64 (0 collision, 1 negative,
  2 positive); `scene_id`, `instance`, `grasp_id` int64.
"""
import numpy as np
import pyarrow.compute as pc
import torch
from torch.utils.data import Dataset as _MapStyle
from torch.utils.data import IterableDataset, get_worker_info

from .dataset import fixed

_GRASP_COLUMNS = ["grasp_id", "object_id", "hand", "object_from_wrist", "q", "q1", "valid"]
_MAPS = ["contact_semantic", "contact_distance"]


def _by_hand(table, hand):
    return table if hand is None else table.filter(pc.equal(table.column("hand"), hand))


def _joints(table, what):
    """The `q` list column as a (rows, dof) float32 array; one dof for every row."""
    lengths = set(pc.list_value_length(table.column("q")).to_pylist())
    if len(lengths) > 1:
        hands = sorted(set(table.column("hand").to_pylist()))
        raise ValueError(f"{what}: the hands {', '.join(hands)} have different joint counts {sorted(lengths)}; pass hand=")
    dof = lengths.pop() if lengths else 0
    flat = table.column("q").combine_chunks().flatten().to_numpy(zero_copy_only=False)
    return flat.reshape(len(table), dof).astype(np.float32)


def _rotation(pose):
    """The rotation matrix of a pose [x y z qw qx qy qz]."""
    w, x, y, z = pose[3:7]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


class _Grasps:
    """The arrays of a grasp table: one row per sample."""

    def __init__(self, table, points_of, maps, n):
        self.grasp_id = np.asarray(table.column("grasp_id").to_numpy(zero_copy_only=False), dtype=np.int64)
        self.object_id = table.column("object_id").to_pylist()
        self.pose = fixed(table.column("object_from_wrist"), 7).astype(np.float32)
        self.q = _joints(table, "grasps")
        self.q1 = table.column("q1").to_numpy(zero_copy_only=False).astype(np.float32)
        self.valid = table.column("valid").to_numpy(zero_copy_only=False).astype(bool)
        self.points_of = points_of
        self.maps = maps
        if maps:
            self.semantic = fixed(table.column("contact_semantic"), n).astype(np.int64)
            self.distance = fixed(table.column("contact_distance"), n).astype(np.float32)

    def __len__(self):
        return len(self.grasp_id)

    def sample(self, i):
        s = {
            "object_points": torch.from_numpy(self.points_of[self.object_id[i]]),
            "object_from_wrist": torch.from_numpy(self.pose[i]),
            "q": torch.from_numpy(self.q[i]),
            "q1": torch.tensor(self.q1[i]),
            "valid": torch.tensor(bool(self.valid[i])),
            "grasp_id": torch.tensor(int(self.grasp_id[i])),
        }
        if self.maps:
            s["contact_semantic"] = torch.from_numpy(self.semantic[i])
            s["contact_distance"] = torch.from_numpy(self.distance[i])
        return s


def _object_points(ds, split, by):
    t = ds.objects(split, by, columns=["object_id", "points"])
    pts = fixed(t.column("points"), ds.cloud_points, 3).astype(np.float32)
    return {o: pts[k] for k, o in enumerate(t.column("object_id").to_pylist())}


class GraspDataset(_MapStyle):
    """The object-level grasps of one split (all in memory); see the module's documentation.
    `by="category_split"` takes the category split's side instead."""

    def __init__(self, ds, split="train", hand=None, by="split", maps=False):
        cols = _GRASP_COLUMNS + (_MAPS if maps else [])
        table = _by_hand(ds.grasps(split, by, columns=cols), hand)
        self._g = _Grasps(table, _object_points(ds, split, by), maps, ds.cloud_points)

    def __len__(self):
        return len(self._g)

    def __getitem__(self, i):
        return self._g.sample(i)


class _ShardIterable(IterableDataset):
    """Shard by shard: DataLoader worker w of W reads shards w, w + W, … of the epoch's shard
    order (a permutation drawn from (seed, epoch) when `shuffle`), each shard's rows in an order
    drawn from (seed, epoch, shard)."""

    def __init__(self, shards, seed, shuffle):
        self.shards = shards
        self.seed = int(seed)
        self.shuffle = shuffle
        self.epoch = 0

    def set_epoch(self, epoch):
        """The epoch whose order the next iteration takes."""
        self.epoch = int(epoch)

    def _rows(self, k):
        """(number of rows, sample function) of shard k."""
        raise NotImplementedError

    def __iter__(self):
        info = get_worker_info()
        worker, workers = (0, 1) if info is None else (info.id, info.num_workers)
        order = np.arange(len(self.shards))
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch]).permutation(len(self.shards))
        for k in order[worker::workers]:
            n, sample = self._rows(int(k))
            rows = np.arange(n)
            if self.shuffle:
                rows = np.random.default_rng([self.seed, self.epoch, int(k)]).permutation(n)
            for r in rows:
                yield sample(int(r))


class IterableGraspDataset(_ShardIterable):
    """The object-level grasps of one split, read shard by shard; see `_ShardIterable`."""

    def __init__(self, ds, split="train", hand=None, by="split", maps=False, seed=0, shuffle=True):
        super().__init__(ds.shards("grasps", split, by), seed, shuffle)
        self.ds, self.hand, self.maps = ds, hand, maps
        self.points_of = _object_points(ds, split, by)

    def _rows(self, k):
        import pyarrow.parquet as pq

        cols = _GRASP_COLUMNS + (_MAPS if self.maps else [])
        g = _Grasps(_by_hand(pq.read_table(self.shards[k], columns=cols), self.hand), self.points_of, self.maps,
                    self.ds.cloud_points)
        return len(g), g.sample


class _SceneGrasps:
    """The arrays of a scene grasp table joined to its object grasps and its scenes' clouds."""

    def __init__(self, sg, scenes, q_of, points, frame, seed):
        if frame not in ("scene", "wrist"):
            raise ValueError(f"frame {frame!r}: scene or wrist")
        self.scene_id = sg.column("scene_id").to_numpy(zero_copy_only=False).astype(np.int64)
        self.instance = sg.column("instance").to_numpy(zero_copy_only=False).astype(np.int64)
        self.grasp_id = sg.column("grasp_id").to_numpy(zero_copy_only=False).astype(np.int64)
        self.pose = fixed(sg.column("scene_from_wrist"), 7).astype(np.float64)
        self.label = sg.column("class").to_numpy(zero_copy_only=False).astype(np.int64)
        self.q = [q_of[int(g)] for g in self.grasp_id]
        self.frame, self.points = frame, int(points)
        self.clouds = {}
        ids = scenes.column("scene_id").to_pylist()
        for k, sid in enumerate(ids):
            cloud = np.asarray(scenes.column("cloud_points")[k].values.flatten().to_numpy(zero_copy_only=False),
                               dtype=np.float64).reshape(-1, 3)
            inst = np.asarray(scenes.column("cloud_instance")[k].values.to_numpy(zero_copy_only=False), dtype=np.int64)
            pick = np.random.default_rng([int(seed), int(sid)]).choice(len(cloud), self.points, replace=len(cloud) < self.points)
            self.clouds[int(sid)] = (cloud[pick], inst[pick])

    def __len__(self):
        return len(self.grasp_id)

    def sample(self, i):
        cloud, inst = self.clouds[int(self.scene_id[i])]
        pose = self.pose[i]
        if self.frame == "wrist":
            cloud = (cloud - pose[:3]) @ _rotation(pose)
        return {
            "cloud": torch.from_numpy(cloud.astype(np.float32)),
            "target": torch.from_numpy(inst == self.instance[i]),
            "scene_from_wrist": torch.from_numpy(pose.astype(np.float32)),
            "q": torch.from_numpy(self.q[i]),
            "label": torch.tensor(int(self.label[i])),
            "scene_id": torch.tensor(int(self.scene_id[i])),
            "instance": torch.tensor(int(self.instance[i])),
            "grasp_id": torch.tensor(int(self.grasp_id[i])),
        }


def _joints_of(ds, hand):
    g = _by_hand(ds.grasps(columns=["grasp_id", "hand", "q"]), hand)
    q = _joints(g, "grasps")
    return {int(x): q[k] for k, x in enumerate(g.column("grasp_id").to_pylist())}


_SCENE_COLUMNS = ["scene_id", "cloud_points", "cloud_instance"]


class SceneGraspDataset(_MapStyle):
    """The scene grasps of one scene split (all in memory); see the module's documentation."""

    def __init__(self, ds, split="train", hand=None, points=1024, frame="scene", seed=0):
        sg = _by_hand(ds.scene_grasps(split), hand)
        self._s = _SceneGrasps(sg, ds.scenes(split, columns=_SCENE_COLUMNS), _joints_of(ds, hand), points, frame, seed)

    def __len__(self):
        return len(self._s)

    def __getitem__(self, i):
        return self._s.sample(i)


class IterableSceneGraspDataset(_ShardIterable):
    """The scene grasps of one scene split, read shard by shard; see `_ShardIterable`."""

    def __init__(self, ds, split="train", hand=None, points=1024, frame="scene", seed=0, shuffle=True):
        super().__init__(ds.shards("scene_grasps", split), seed, shuffle)
        self.scene_shards = [p.replace("/scene_grasps/scene_grasps-", "/scenes/scenes-") for p in self.shards]
        self.hand, self.points, self.frame = hand, points, frame
        self.q_of = _joints_of(ds, hand)

    def _rows(self, k):
        import pyarrow.parquet as pq

        sg = _by_hand(pq.read_table(self.shards[k]), self.hand)
        s = _SceneGrasps(sg, pq.read_table(self.scene_shards[k], columns=_SCENE_COLUMNS), self.q_of, self.points,
                         self.frame, self.seed)
        return len(s), s.sample


__all__ = ["GraspDataset", "IterableGraspDataset", "SceneGraspDataset", "IterableSceneGraspDataset"]
