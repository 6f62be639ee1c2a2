"""The on-disk extract format (reader/writer), synchronisation, scenes, windows, shard merge.

Pure numpy/opencv; the bag-reading side lives in :mod:`skyeye_ros.extract`.
"""

from .build import ArrayFrame, write_extract
from .extract import KINDS, SCHEMA_VERSION, Extract, FrameRecord, frame_filename
from .merge import find_shards, merge_shards, parse_shard, shard_dir, shard_range
from .plan import BagIndex, ExtractConfig, PlannedFrame, Summary, plan_extract
from .scenes import split_scenes
from .sync import PoseTrack, build_pose_track, clean_stamps, match_stamps, pose_from_xyz_quat
from .windows import Window, WindowConfig, build_windows, implicit_windows
from .writer import ExtractWriter

__all__ = [
    "ArrayFrame",
    "write_extract",
    "KINDS",
    "SCHEMA_VERSION",
    "Extract",
    "FrameRecord",
    "frame_filename",
    "find_shards",
    "merge_shards",
    "parse_shard",
    "shard_dir",
    "shard_range",
    "BagIndex",
    "ExtractConfig",
    "PlannedFrame",
    "Summary",
    "plan_extract",
    "split_scenes",
    "PoseTrack",
    "build_pose_track",
    "clean_stamps",
    "match_stamps",
    "pose_from_xyz_quat",
    "Window",
    "WindowConfig",
    "build_windows",
    "implicit_windows",
    "ExtractWriter",
]
