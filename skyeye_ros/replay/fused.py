"""``skyeye replay --fuse``: the fused odom-frame map of a replay, its bag topics and its score (no rclpy).

:class:`FusionSink` is a replay sink (:mod:`.sinks`). For every frame with an odometry pose and a camera mounting
it fuses the published classes (and the model confidence offline; 1 through the node, which does not publish
it) into a :class:`skyeye_core.fusion.LocalMap` placed with ``T_odom_grid = T_odom_base(stamp) @ T_base_cam``
(times the levelling rotation when the images of a pitched camera were levelled, as the live node places it), writes ``/bev/fused_map`` and ``/bev/fused_costmap`` (the node's
encodings, frame = the odometry frame) into the output bag, and scores the fused map with
:class:`skyeye_core.fusion.FusionScorer` against the BEV GT accumulated into the same odom window (the GT in
its levelled grid frame). ``finish`` gives the ``fused`` section of metrics.json.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from skyeye_core.fusion import FusionConfig, FusionScorer
from skyeye_core.geometry import levelled_T_odom_cam

from ..bag import messages as M
from ..bag import typestore
from ..node.grid_publish import GridEncoder
from .sinks import FrameOutput, Sink, latency_summary

__all__ = ["FusionSink", "FUSED_TOPICS"]

FUSED_MAP_TOPIC = "/bev/fused_map"
FUSED_COSTMAP_TOPIC = "/bev/fused_costmap"
FUSED_TOPICS = {FUSED_MAP_TOPIC: M.MSGTYPE_OCCUPANCY_GRID, FUSED_COSTMAP_TOPIC: M.MSGTYPE_OCCUPANCY_GRID}


class FusionSink(Sink):
    """Fuses, writes and scores (see the module docstring).

    Args:
        metadata: the model's ModelMetadata.
        params: the node parameters (cost table, camera height, threshold) of the replay.
        config: :class:`FusionConfig`.
        odom_frame: frame_id of the fused grids (the bag's odometry frame).
    """

    key = "fused"
    topics = FUSED_TOPICS

    def __init__(self, metadata, params, config: FusionConfig | None = None, odom_frame: str = "odom") -> None:
        self.encoder = GridEncoder(metadata, params)
        self.config = config or FusionConfig()
        self.scorer = FusionScorer(metadata.grid, self.config, tuple(metadata.class_names))
        self.odom_frame = odom_frame or "odom"
        self.ground_y_m = self.encoder.camera_height_m
        self._messages: list = []
        self._cpu_ms: list[float] = []
        self.skipped = 0
        self.frames = 0

    def add(self, out: FrameOutput) -> None:
        self._messages = []
        T_cam, T_grid = out.T_odom_cam, out.T_odom_grid  # T_grid: the prediction's (levelled or camera-axes) grid
        if T_cam is None or not np.all(np.isfinite(T_cam)):
            self.skipped += 1
            return
        conf = out.confidence if out.confidence is not None else None
        c0 = time.process_time()
        gt = out.frame.bev_gt
        if gt is not None:
            self.scorer.add(out.classes, conf, gt, T_grid, self.ground_y_m, levelled_T_odom_cam(T_cam))
        else:
            self.scorer.fused.update(out.classes, conf, T_grid, self.ground_y_m)
        self._cpu_ms.append((time.process_time() - c0) * 1e3)
        self.frames += 1
        view = self.scorer.fused.view()
        fields = {"resolution": view.cell_m, "width": int(view.classes.shape[1]), "height": int(view.classes.shape[0]),
                  "origin_xyz": (view.origin_xy_m[0], view.origin_xy_m[1], view.ground_z_m),
                  "origin_quat_xyzw": (0.0, 0.0, 0.0, 1.0)}
        ts = typestore()
        for topic, data in ((FUSED_MAP_TOPIC, self.encoder.semantic_ids(view.classes)),
                            (FUSED_COSTMAP_TOPIC, self.encoder.costs(view.classes))):
            msg = M.occupancy_grid_msg({**fields, "data": data.tobytes()}, out.stamp_ns, self.odom_frame)
            self._messages.append((topic, M.MSGTYPE_OCCUPANCY_GRID, bytes(ts.serialize_cdr(msg, M.MSGTYPE_OCCUPANCY_GRID))))

    def messages(self) -> list:
        """``[(topic, msgtype, CDR bytes)]`` of the last frame added (empty when it was not fused)."""
        return self._messages

    def finish(self, out_dir: Path) -> dict:
        res = self.scorer.result() if self.scorer.frames else {"miou": None, "frames": 0}
        res["fused_frames"] = self.frames
        res["skipped_no_pose"] = self.skipped
        res["fusion_and_scoring_cpu_ms"] = latency_summary(self._cpu_ms)
        res["frame_id"] = self.odom_frame
        return res
