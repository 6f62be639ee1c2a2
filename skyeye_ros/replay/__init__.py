"""Replay bags through a SkyEye model (or the live node): output bag, metrics, pictures, index.html.

* :mod:`.inputs`: the bag's camera frames with intrinsics, BEV GT (on the model grid), FV labels, odometry.
* :mod:`.grids`: the node's output messages as rosbags messages (the node's own encoder).
* :mod:`.live`: ``--through-node``: a child ``skyeye_bev_node`` fed over DDS at the recorded rate (rclpy, lazily).
* :mod:`.sinks`: per-frame consumers (metrics, pictures; fusion hooks in here).
* :mod:`.pictures`: frame sheets, error / comparison maps, the replay video.
* :mod:`.report`: metrics.json, metrics.md, index.html.
* :mod:`.run`: :func:`replay`, what ``skyeye replay`` calls.

Never imports rclpy at import time (docs/replay.md).
"""

from .run import GT_RULE, ReplayResult, replay
from .sinks import FrameOutput, Sink

__all__ = ["replay", "ReplayResult", "GT_RULE", "FrameOutput", "Sink"]
