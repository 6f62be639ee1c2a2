"""The node's temporal fusion: odometry in, ``bev/fused_map`` and ``bev/fused_costmap`` out (messages only).

:class:`NodeFusion` owns the :class:`~skyeye_core.fusion.LocalMap`, the :class:`~.odometry.OdomBuffer` and the
fusion counters. The executor thread calls :meth:`on_odometry` for every ``nav_msgs/Odometry``; the worker calls
:meth:`fuse` after the single-frame grids of a frame are out. A frame is fused with ``T_odom_grid =
T_odom_base(stamp) @ T_base_cam`` where ``T_odom_base`` is interpolated at the image stamp and ``T_base_cam``
comes from ``camera_to_grid_frame_xyz/rpy`` (the camera's pose in the odometry's child frame), times the levelling
rotation when the node levels a pitched camera's images (``T_base_grid``). Frames without a
pose near their stamp are counted and not fused; NaN or a jump in the odometry resets the map and says so.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable

import numpy as np

from skyeye_core.fusion import LocalMap, load_fusion_config
from skyeye_core.geometry import T_cam_grid_of
from skyeye_ros import convert
from skyeye_ros.convert import stamp_to_ns

from .grid_publish import GridEncoder, T_base_cam_from_params, levelling_from_params
from .odometry import OdomBuffer, odometry_to_T

__all__ = ["NodeFusion", "SKIP_REASONS"]

# Why a frame was not fused (diagnostics ``fusion_skipped_<reason>``).
SKIP_REASONS = ("no_odometry", "odom_before", "odom_after", "odom_gap", "out_of_order", "error")


class NodeFusion:
    """Fusion state of one configured node.

    Args:
        params: the node's ``NodeParams``.
        encoder: the node's :class:`GridEncoder` (grid, class ids, cost table, camera height).
        log_warn: a logger's ``warning`` (resets, frame-id mismatches, missing odometry).
    Raises:
        ConfigError: ``fusion_config`` is not a valid FusionConfig YAML.
    """

    def __init__(self, params, encoder: GridEncoder, log_warn: Callable[[str], object]) -> None:
        self.params = params
        self.encoder = encoder
        self.config = load_fusion_config(params.fusion_config or None)
        md = encoder.metadata
        self.map = LocalMap(md.grid, self.config, tuple(md.class_names))
        self.buffer = OdomBuffer(params.odom_max_gap_s, params.odom_max_jump_m)
        self.T_base_cam = T_base_cam_from_params(params)
        self.T_base_grid = self.T_base_cam @ T_cam_grid_of(levelling_from_params(params))  # the model's grid frame
        self.ground_y_m = encoder.camera_height_m
        self._warn = log_warn
        self._lock = threading.Lock()
        self._reset_reason: str | None = None
        self._warned: set = set()
        self.frame_id: str | None = None
        self.counts: Counter = Counter()
        self.last_reset = ""
        self._last_stamp_ns: int | None = None
        self._fuse_ms: deque = deque(maxlen=200)
        self._new_problems = 0

    # ---- executor thread -------------------------------------------------------------
    def on_odometry(self, msg, topic: str) -> None:
        frame_id = msg.header.frame_id
        if self.params.odom_frame and frame_id != self.params.odom_frame:
            self._count("odom_rejected_frame_id")
            self._warn_once(("frame", frame_id), f"{topic}: header.frame_id '{frame_id}' is not the configured "
                                                 f"odom_frame '{self.params.odom_frame}'; these poses are ignored")
            return
        child = msg.child_frame_id
        if self.params.grid_frame and child and child != self.params.grid_frame:
            self._warn_once(("child", child), f"{topic}: child_frame_id '{child}' differs from grid_frame "
                                              f"'{self.params.grid_frame}'; camera_to_grid_frame_xyz/rpy are used "
                                              f"as the camera's pose in '{child}'")
        stamp_ns = stamp_to_ns(msg.header.stamp)
        event = self.buffer.add(stamp_ns, odometry_to_T(msg))
        if event == "ok":
            with self._lock:
                self.frame_id = frame_id
            return
        self._count(f"odom_{event}")
        if event in ("invalid", "jump"):
            what = "is not a valid pose (NaN or a non-unit quaternion)" if event == "invalid" else (
                f"jumped more than odom_max_jump_m = {self.params.odom_max_jump_m} m")
            reason = f"{topic}: odometry at stamp {stamp_ns} {what}; the fused map is reset"
            with self._lock:
                self._reset_reason = reason
            self._warn(reason)

    # ---- worker thread -------------------------------------------------------------------
    def fuse(self, classes_zx: np.ndarray, confidence_zx: np.ndarray, stamp, stamp_ns: int):
        """Fuse one frame; returns ``(fused_map_msg, fused_costmap_msg)`` or None (the reason is counted)."""
        with self._lock:
            reset, self._reset_reason = self._reset_reason, None
            frame_id = self.frame_id
        if reset is not None:
            self.map.reset()
            self._last_stamp_ns = None
            self.counts["resets"] += 1
            self.last_reset = reset
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            return self._skip("out_of_order")
        if self.buffer.newest_ns is None or self.buffer.newest_ns < stamp_ns:
            self.buffer.wait_for(stamp_ns, self.params.odom_wait_s)
        look = self.buffer.lookup(stamp_ns)
        if look.T is None:
            if look.reason == "no_odometry" and self.buffer.received == 0:
                self._warn_once("none", f"fuse is true but no nav_msgs/Odometry has arrived on "
                                        f"{self.params.odom_topic}: fusion is disabled until it does; the "
                                        "single-frame outputs continue")
                return self._skip("no_odometry")
            return self._skip("no_odometry" if look.reason == "no_odometry" else f"odom_{look.reason}")
        c0 = time.thread_time()
        try:
            classes = self.encoder.classes_with_unknown(classes_zx, confidence_zx)
            self.map.update(classes, confidence_zx, look.T @ self.T_base_grid, self.ground_y_m)
            view = self.map.view()
            msgs = (self._grid_msg(self.encoder.semantic_ids(view.classes), view, stamp, frame_id),
                    self._grid_msg(self.encoder.costs(view.classes), view, stamp, frame_id))
        except Exception as exc:  # noqa: BLE001 - the single-frame outputs are out already; keep serving
            self._warn_once(("error", type(exc).__name__), f"fusion failed: {type(exc).__name__}: {exc}")
            return self._skip("error")
        self._fuse_ms.append((time.thread_time() - c0) * 1e3)
        self._last_stamp_ns = stamp_ns
        self.counts["fused"] += 1
        return msgs

    def _grid_msg(self, data_int8: np.ndarray, view, stamp, frame_id: str):
        from nav_msgs.msg import OccupancyGrid

        n = data_int8.shape[0]
        fields = {"resolution": view.cell_m, "width": int(data_int8.shape[1]), "height": int(n),
                  "origin_xyz": (view.origin_xy_m[0], view.origin_xy_m[1], view.ground_z_m),
                  "origin_quat_xyzw": (0.0, 0.0, 0.0, 1.0), "data": data_int8.tobytes()}
        msg = convert.fill_occupancy_msg(OccupancyGrid(), fields)
        msg.header.stamp = stamp
        msg.header.frame_id = frame_id or self.params.odom_frame or "odom"
        msg.info.map_load_time = stamp
        return msg

    def _skip(self, reason: str) -> None:
        self._count(f"skipped_{reason}")
        return None

    def _count(self, key: str) -> None:
        with self._lock:
            self.counts[key] += 1
            self._new_problems += 1

    def _warn_once(self, key, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self._warn(message)

    # ---- diagnostics -----------------------------------------------------------------
    def snapshot(self) -> tuple[int, str, dict]:
        """``(level, message, values)`` of the ``skyeye_bev: fusion`` diagnostics status."""
        with self._lock:
            counts = dict(self.counts)
            new, self._new_problems = self._new_problems, 0
        values = {"fused_frames": counts.get("fused", 0), "map_resets": counts.get("resets", 0),
                  "odom_received": self.buffer.received}
        for r in SKIP_REASONS:
            values[f"fusion_skipped_{r}"] = counts.get(f"skipped_{r}", 0)
        for r in ("rejected_frame_id", "out_of_order", "duplicate", "invalid", "jump"):
            values[f"odom_{r}"] = counts.get(f"odom_{r}", 0)
        ms = np.asarray(self._fuse_ms) if self._fuse_ms else np.array([np.nan])
        values["fusion_cpu_p50_ms"] = round(float(np.percentile(ms, 50)), 2)
        values["fusion_cpu_p95_ms"] = round(float(np.percentile(ms, 95)), 2)
        values["map_cells"] = f"{self.map.window.n}x{self.map.window.n}"
        values["map_cell_m"] = round(self.map.window.cell_m, 5)
        values["map_origin_xy_m"] = "{:.3f}, {:.3f}".format(*self.map.window.origin_xy_m)
        values["odom_topic"] = self.params.odom_topic
        values["last_reset"] = self.last_reset
        if self.buffer.received == 0:
            return 1, f"no odometry on {self.params.odom_topic}: fusion disabled, single-frame outputs continue", values
        if new:
            skipped = sum(values[f"fusion_skipped_{r}"] for r in SKIP_REASONS)
            return 1, (f"{skipped} frame(s) not fused so far (no odometry near their stamp or bad odometry); "
                       f"{values['map_resets']} map reset(s)"), values
        return 0, "ok", values
