"""A dataset folder written by `synth`: its manifest, its tables by split, and the joins.

Frames and units are those of docs/SCHEMA.md: metres, radians, kilograms; poses are
[x, y, z, qw, qx, qy, qz] named target_from_source (`object_from_wrist`, `scene_from_wrist`).

The farm cuts its units by split, so every object and grasp shard holds one side of the default
split (`objects.split`) and of the category split (`objects.category_split`), and every scene and
scene grasp shard one side of the scene split (`scenes.split`). A shard's side is read from the
column of its unit's `objects` or `scenes` shard; a split's rows are the rows of its shards.
"""
import builtins
import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

#: The dataset schema version this package reads (`manifest.json`'s `schema_version`).
SCHEMA_VERSION = 11
#: The split names, as in the dataset's `split` columns and Hugging Face's configs.
SPLITS = ("train", "validation", "test")
#: The Parquet tables of a dataset.
TABLES = ("objects", "grasps", "scenes", "scene_grasps", "hands")
#: Which split column sides a table's shards: (owner table, allowed columns).
_SIDED_BY = {
    "objects": ("objects", ("split", "category_split")),
    "grasps": ("objects", ("split", "category_split")),
    "scenes": ("scenes", ("split",)),
    "scene_grasps": ("scenes", ("split",)),
}


class DatasetError(Exception):
    """A dataset this package cannot read: the message names the file and the field."""


def _unit(path, table):
    """The unit id of a shard path `TABLE/TABLE-ID.parquet` (None for another file)."""
    prefix = f"{table}/{table}-"
    if path.startswith(prefix) and path.endswith(".parquet"):
        return path[len(prefix):-len(".parquet")]
    return None


def fixed(column, *shape):
    """A fixed-size list column (nested any depth) as a numpy array of shape (rows, *shape)."""
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    rows = len(arr)
    while pa.types.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(rows, *shape)


def one_hot(contact_semantic, classes=6):
    """Ω (..., N) uint8 → one-hot (..., N, 6) float32: 0 none, 1 thumb … 5 little."""
    return np.eye(classes, dtype=np.float32)[np.asarray(contact_semantic)]


class Dataset:
    """A dataset folder written by `synth` (see the module's documentation)."""

    def __init__(self, root):
        self.root = os.fspath(root)
        path = os.path.join(self.root, "manifest.json")
        try:
            with builtins.open(path) as f:
                self.manifest = json.load(f)
        except FileNotFoundError:
            raise DatasetError(f"{path}: no manifest (not a dexfarm dataset, or its run has not merged yet)") from None
        except json.JSONDecodeError as e:
            raise DatasetError(f"{path}: not JSON ({e})") from None
        version = self.manifest.get("schema_version")
        if version != SCHEMA_VERSION:
            raise DatasetError(
                f"{path}: schema_version {version!r}, this package reads {SCHEMA_VERSION} "
                "(install the package of the farm that wrote the dataset)")
        self.paths = [f["path"] for f in self.manifest.get("files", [])]
        self._sides = {}

    # --- the manifest -----------------------------------------------------------------------

    @property
    def seed(self):
        """The master seed of the run."""
        return self.manifest["settings"]["seed"]

    @property
    def hand_names(self):
        """The hands of the run, in the settings' order."""
        return list(self.manifest["settings"]["hands"])

    @property
    def cloud_points(self):
        """N, the object cloud size."""
        return int(self.manifest["settings"]["db"]["cloud_points"])

    def rows(self, table):
        """Rows of a table, from the manifest."""
        return int(self.manifest.get("rows", {}).get(table, 0))

    # --- shards and their sides -------------------------------------------------------------

    def side(self, table, relpath, by="split"):
        """The split (`train`, `validation`, `test`) of one shard of `table`, or None for a
        shard without rows. `by` is `split` or, for objects and grasps, `category_split`."""
        owner, allowed = _SIDED_BY[table]
        if by not in allowed:
            raise ValueError(f"{table}: split by {by!r}; this table is split by {', '.join(allowed)}")
        unit = _unit(relpath, table)
        key = (owner, unit, by)
        if key not in self._sides:
            owner_path = os.path.join(self.root, owner, f"{owner}-{unit}.parquet")
            values = pq.read_table(owner_path, columns=[by]).column(by).to_pylist()
            s = values[0] if values else None
            if s is not None and s not in SPLITS:
                raise DatasetError(f"{owner_path}: {by} {s!r} is none of {', '.join(SPLITS)}")
            self._sides[key] = s
        return self._sides[key]

    def shards(self, table, split=None, by="split"):
        """The Parquet shards of `table` (absolute paths, manifest order), those of one split
        when `split` is given."""
        if table not in TABLES:
            raise ValueError(f"no table {table!r}; the tables are {', '.join(TABLES)}")
        if table == "hands":
            rel = [p for p in self.paths if p == "hands/hands.parquet"]
        else:
            rel = [p for p in self.paths if _unit(p, table) is not None]
        if split is not None:
            if split not in SPLITS:
                raise ValueError(f"split {split!r} is none of {', '.join(SPLITS)}")
            if table == "hands":
                raise ValueError("the hands table is not split")
            rel = [p for p in rel if self.side(table, p, by) == split]
        return [os.path.join(self.root, p) for p in rel]

    def table(self, table, split=None, by="split", columns=None):
        """A whole table (or one split of it) as one pyarrow.Table."""
        files = self.shards(table, split, by)
        parts = [pq.read_table(f, columns=columns) for f in files]
        if parts:
            return pa.concat_tables(parts)
        # no shard: an empty table with the schema of any shard of the table
        any_shard = self.shards(table)
        if any_shard:
            return pq.read_table(any_shard[0], columns=columns).slice(0, 0)
        raise DatasetError(f"{self.root}: the manifest lists no shard of {table}")

    def objects(self, split=None, by="split", columns=None):
        """The `objects` table (canonical clouds in the object frame, m)."""
        return self.table("objects", split, by, columns)

    def grasps(self, split=None, by="split", columns=None):
        """The object-level `grasps` table (wrist poses in the object frame)."""
        return self.table("grasps", split, by, columns)

    def scenes(self, split=None, columns=None):
        """The `scenes` table (partial clouds in the scene frame)."""
        return self.table("scenes", split, "split", columns)

    def scene_grasps(self, split=None, columns=None):
        """The `scene_grasps` table (wrist poses in the scene frame, the classes)."""
        return self.table("scene_grasps", split, "split", columns)

    def hands(self):
        """The `hands` table as a list of dicts (joint names and limits in rad)."""
        return self.table("hands").to_pylist()

    def object_splits(self, by="split"):
        """object_id → its split (the `split` or `category_split` column)."""
        t = self.objects(columns=["object_id", by])
        return dict(zip(t.column("object_id").to_pylist(), t.column(by).to_pylist()))

    # --- joins ------------------------------------------------------------------------------

    def scene_grasps_joined(self, split=None, grasp_columns=None, object_columns=None, columns=None):
        """Every scene grasp of a split joined to its object grasp and its object: the scene
        grasp's columns as they are, then the object grasp's as `grasps.NAME` and the object's
        as `objects.NAME` (by default all but the maps and the clouds)."""
        sg = self.scene_grasps(split, columns)
        if grasp_columns is None:
            grasp_columns = [c for c in self.grasps().schema.names
                             if c not in ("contact_semantic", "contact_palm", "contact_distance")]
        if object_columns is None:
            object_columns = [c for c in self.objects().schema.names if c not in ("points", "normals", "part_labels")]
        g = self.grasps(columns=sorted(set(grasp_columns) | {"grasp_id"}))
        o = self.objects(columns=sorted(set(object_columns) | {"object_id"}))
        gi = _index(g.column("grasp_id").to_pylist(), "grasps.grasp_id")
        oi = _index(o.column("object_id").to_pylist(), "objects.object_id")
        rows_g = _lookup(gi, sg.column("grasp_id").to_pylist(), self.root, "scene_grasps.grasp_id")
        g_taken = g.take(pa.array(rows_g, pa.int64()))
        rows_o = _lookup(oi, g_taken.column("object_id").to_pylist(), self.root, "grasps.object_id")
        o_taken = o.take(pa.array(rows_o, pa.int64()))
        out = sg
        for c in grasp_columns:
            out = out.append_column(f"grasps.{c}", g_taken.column(c))
        for c in object_columns:
            out = out.append_column(f"objects.{c}", o_taken.column(c))
        return out

    def __repr__(self):
        return (f"dexfarm.Dataset({self.root!r}: {self.rows('objects')} objects, {self.rows('grasps')} grasps, "
                f"{self.rows('scenes')} scenes, {self.rows('scene_grasps')} scene grasps, hands {self.hand_names})")


def _index(keys, what):
    out = {}
    for i, k in enumerate(keys):
        if k in out:
            raise DatasetError(f"{what}: {k!r} appears twice")
        out[k] = i
    return out


def _lookup(index, keys, root, what):
    try:
        return [index[k] for k in keys]
    except KeyError as e:
        raise DatasetError(f"{root}: {what} {e.args[0]!r} joins no row") from None


def open(root):  # noqa: A001 (dexfarm.open, like io.open)
    """Open a dataset folder written by `synth`."""
    return Dataset(root)
