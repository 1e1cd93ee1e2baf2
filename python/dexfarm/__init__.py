"""Read dexfarm grasp datasets: typed tables by split, joins, and PyTorch datasets.

    import dexfarm
    ds = dexfarm.open("output/latest")
    ds.grasps(split="test")              # pyarrow.Table: the test objects' grasps
    ds.scene_grasps_joined("train")      # scene grasp → object grasp → object
    import dexfarm.torch                 # GraspDataset, SceneGraspDataset (needs torch)

Frames and units are those of docs/SCHEMA.md (metres, radians; poses [x y z qw qx qy qz]).
"""
from .dataset import SCHEMA_VERSION, SPLITS, TABLES, Dataset, DatasetError, fixed, one_hot, open

__all__ = ["SCHEMA_VERSION", "SPLITS", "TABLES", "Dataset", "DatasetError", "fixed", "one_hot", "open"]
__version__ = "0.11.0"
