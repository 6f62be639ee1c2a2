"""KITTI-360 folder layout -> rosbag2 with the SkyEye topics (``skyeye kitti360-to-bag``; docs/kitti360.md).

* :func:`kitti360_to_bag`: the converter (streamed, atomic).
* :mod:`.layout`, :mod:`.calib`, :mod:`.poses`: the dataset's files and frames.
* :mod:`.bev`: BEV ground truth of the KITTI-360 BEV release (sideways masks).
The KITTI-360 label table lives in :mod:`skyeye_core.datasets.kitti360`.
"""

from .convert import kitti360_to_bag, parse_frame_range

__all__ = ["kitti360_to_bag", "parse_frame_range"]
