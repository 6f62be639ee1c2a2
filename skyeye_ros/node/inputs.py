"""Input messages -> what the worker needs (no rclpy; works on rclpy and rosbags messages alike).

Conversions are :mod:`skyeye_ros.convert`'s; this module only adds the node's checks and turns
every failure into a :class:`~skyeye_ros.node.rejects.FrameRejected` naming the topic and the
problem. These functions run in the subscription callbacks, so they do nothing but convert.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from skyeye_ros import convert
from skyeye_ros.convert import stamp_to_ns

from .rejects import FrameRejected
from .sync import CameraIntrinsics

__all__ = ["Frame", "frame_from_image", "frame_from_compressed", "intrinsics_from_camera_info"]


@dataclass(frozen=True)
class Frame:
    """One camera frame waiting for the model.

    Attributes:
        rgb: (H, W, 3) uint8 RGB at the camera's resolution.
        stamp: the image's ``header.stamp`` object (copied into every output header).
        stamp_ns: the same stamp in integer nanoseconds.
        frame_id: the image's optical frame.
        convert_ms: wall time spent converting the message in the callback (node overhead).
        convert_cpu_ms: the same as CPU time of the callback thread (robust to a loaded machine).
    """

    rgb: np.ndarray
    stamp: Any
    stamp_ns: int
    frame_id: str
    convert_ms: float
    convert_cpu_ms: float = 0.0




def _check_frame_id(msg: Any, topic: str) -> str:
    frame_id = msg.header.frame_id
    if not frame_id:
        raise FrameRejected("empty_frame_id", f"{topic}: header.frame_id is empty; the camera driver must set it "
                                              "to the camera's optical frame")
    return frame_id


def frame_from_image(msg: Any, topic: str) -> Frame:
    """``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) -> :class:`Frame`."""
    t0, c0 = time.perf_counter(), time.thread_time()
    frame_id = _check_frame_id(msg, topic)
    try:
        rgb = convert.image_to_rgb(msg)
    except Exception as exc:  # noqa: BLE001 - any conversion failure rejects this frame only
        raise FrameRejected("image", f"{topic}: {_one_line(exc)}") from None
    return Frame(rgb, msg.header.stamp, stamp_to_ns(msg.header.stamp), frame_id, (time.perf_counter() - t0) * 1e3,
                 (time.thread_time() - c0) * 1e3)


def frame_from_compressed(msg: Any, topic: str) -> Frame:
    """``sensor_msgs/CompressedImage`` (jpeg/png, colour or mono8) -> :class:`Frame`."""
    import cv2

    t0, c0 = time.perf_counter(), time.thread_time()
    frame_id = _check_frame_id(msg, topic)
    try:
        arr = convert.compressed_to_numpy(msg)
    except Exception as exc:  # noqa: BLE001
        raise FrameRejected("image", f"{topic}: {_one_line(exc)}") from None
    if arr.dtype != np.uint8:
        raise FrameRejected("image", f"{topic}: decoded a {arr.dtype} image (format {msg.format!r}); "
                                     "expected an 8-bit colour or mono camera image")
    if arr.ndim == 2:
        arr = cv2.cvtColor(arr, cv2.COLOR_GRAY2RGB)
    return Frame(arr, msg.header.stamp, stamp_to_ns(msg.header.stamp), frame_id, (time.perf_counter() - t0) * 1e3,
                 (time.thread_time() - c0) * 1e3)


def intrinsics_from_camera_info(msg: Any, rectified: bool) -> CameraIntrinsics:
    """``sensor_msgs/CameraInfo`` -> cache entry; an unusable one carries its ``error`` instead of K."""
    stamp_ns = stamp_to_ns(msg.header.stamp)
    try:
        K, wh = convert.camera_info_to_K(msg, rectified=rectified)
    except Exception as exc:  # noqa: BLE001
        return CameraIntrinsics(None, None, stamp_ns, msg.header.frame_id, error=_one_line(exc))
    return CameraIntrinsics(np.asarray(K, dtype=np.float64), (int(wh[0]), int(wh[1])), stamp_ns, msg.header.frame_id)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
