"""Demonstrations in other tools' formats: LeRobot datasets, ROS bags and HDF5
(robomimic, Minari), read into a memory, and a memory written as a LeRobot dataset.

Each importer reads its source as episodes and writes them through one staging step
(mlr.interop.staging): the recordings appear in the memory all at once, or, on any
error, not at all. docs/interop.md says what each format's parts become.
"""

from mlr.interop.hdf5 import import_hdf5, import_minari, import_robomimic
from mlr.interop.lerobot import export_lerobot, import_lerobot
from mlr.interop.rosbag import import_rosbag

__all__ = ["export_lerobot", "import_hdf5", "import_lerobot", "import_minari", "import_robomimic", "import_rosbag"]
