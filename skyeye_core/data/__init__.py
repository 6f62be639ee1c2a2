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

__all__ = [n for n, v in dict(globals()).items() if not n.startswith("_") and not isinstance(v, type(__import__("sys")))]
