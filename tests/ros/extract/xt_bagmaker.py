"""Tiny synthetic bags for the extract tests (built with skyeye_ros.bag.BagWriter).

Trajectory with an exactly interpolable pose: translation linear in time, yaw at a constant
rate (SLERP of a constant-rate rotation is exact), so the extracted camera poses have a known
answer at every image stamp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skyeye_core.geometry import R_BASE_CAM_OPTICAL, make_K, make_T, rpy_to_R
from skyeye_ros.bag import BagWriter
from skyeye_ros.bag import messages as m

MS = 1_000_000
T_BASE_CAM = make_T(R_BASE_CAM_OPTICAL, [1.5, 0.0, 1.6])
K = make_K(40.0, 40.0, 15.5, 7.5)
WH = (32, 16)
V_MPS = np.array([5.0, 0.5, 0.0])
YAW_RATE = 0.2  # rad/s


def T_odom_base(t_s: float) -> np.ndarray:
    return make_T(rpy_to_R(0.0, 0.0, YAW_RATE * t_s), V_MPS * t_s)


def image_of(k: int) -> np.ndarray:
    rng = np.random.default_rng(k)
    return rng.integers(0, 255, (WH[1], WH[0], 3), dtype=np.uint8)


def labels_of(k: int) -> np.ndarray:
    lab = np.full((WH[1], WH[0]), k % 10, np.uint8)
    lab[0, 0] = 255
    return lab


def make_bag(path: Path, n: int = 20, t0_ms: int = 1000, dt_ms: int = 100, gap_after: int | None = None, gap_ms: int = 3000,
             label_every: int = 1, label_offset_ms: dict | None = None, odom_start_ms: int | None = None,
             odom_end_ms: int | None = None, duplicate: int | None = None, bad_quat_ms: int | None = None,
             k_change_at: int | None = None, with_depth: bool = True, with_odom: bool = True, with_labels: bool = True,
             compressed: bool = False) -> tuple[Path, list[int]]:
    """Write a bag; returns (path, image stamps in ns)."""
    stamps = []
    t = t0_ms
    for k in range(n):
        stamps.append(t * MS)
        t += dt_ms + (gap_ms if gap_after is not None and k == gap_after else 0)
    label_offset_ms = label_offset_ms or {}
    with BagWriter(path) as bag:
        bag.write("/tf_static", m.MSGTYPE_TF, m.tf_message([(T_BASE_CAM, "base_link", "camera_optical_frame", 0)]), 0)
        if with_odom:
            o0 = odom_start_ms if odom_start_ms is not None else 0
            o1 = odom_end_ms if odom_end_ms is not None else t + 100
            for ms in range(o0, o1, 20):  # 50 Hz
                msg = m.odometry_msg(T_odom_base(ms / 1000.0), ms * MS)
                if bad_quat_ms is not None and ms == bad_quat_ms:
                    msg.pose.pose.orientation.w = 2.0
                bag.write("/odom", m.MSGTYPE_ODOMETRY, msg, ms * MS)
        for k, s in enumerate(stamps):
            Kk = K if k_change_at is None or k < k_change_at else make_K(41.0, 41.0, 15.5, 7.5)
            bag.write("/camera/camera_info", m.MSGTYPE_CAMERA_INFO, m.camera_info_msg(Kk, WH[0], WH[1], s, "camera_optical_frame"), s)
            if compressed:
                bag.write("/camera/image_raw/compressed", m.MSGTYPE_COMPRESSED_IMAGE,
                          m.compressed_image_msg(image_of(k), s, "camera_optical_frame", fmt="png"), s)
            else:
                bag.write("/camera/image_raw", m.MSGTYPE_IMAGE, m.image_msg(image_of(k), "rgb8", s, "camera_optical_frame"), s)
            if duplicate is not None and k == duplicate:
                bag.write("/camera/image_raw", m.MSGTYPE_IMAGE, m.image_msg(image_of(k + 100), "rgb8", s, "camera_optical_frame"), s)
            if with_labels and k % label_every == 0:
                ls = s + label_offset_ms.get(k, 0) * MS
                bag.write("/camera/semantic", m.MSGTYPE_IMAGE, m.image_msg(labels_of(k), "mono8", ls, "camera_optical_frame"), s + 5 * MS)
            if with_depth:
                d = np.full((WH[1], WH[0]), 5.0 + k * 0.001, np.float32)
                bag.write("/camera/depth", m.MSGTYPE_IMAGE, m.image_msg(d, "32FC1", s, "camera_optical_frame"), s)
    return path, stamps
