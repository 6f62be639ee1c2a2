"""``record_drive``: render a simulated drive and record it as a rosbag2 bag (DESIGN.md section 4).

Topics (names from the topic map, default ``msg_configs/topics_default.yaml``), every message of
frame k stamped ``start_time_ns + k * 100 ms`` (header stamp = log time):

* ``image``: sensor_msgs/Image rgb8, or ``image_compressed``: CompressedImage jpeg (``compressed``)
* ``camera_info``: K and P = [K | 0] of the image size, frame_id = the optical frame
* ``fv_semantic``: Image mono8, FV class ids, 255 = unlabelled
* ``odometry``: nav_msgs/Odometry odom -> base_link (pose + twist in base_link)
* ``extrinsics``: /tf_static base_link -> optical frame, once at the first stamp; with ``tf_pitch_error_deg`` E
  it carries the camera pitched by ``pitch_deg + E`` while the images are rendered at ``pitch_deg`` (a
  miscalibrated camera: every tool reading the bag's extrinsics sees the wrong pitch; the GT stays true)
* ``depth_gt``: Image 32FC1 metres, or 16UC1 millimetres (0 = no depth, also beyond 65.535 m)
* ``bev_gt``: OccupancyGrid (semantic ids, -1 unknown) in the optical frame, laid on the ground

No wall-clock time enters the bag, so the same arguments give byte-identical files.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import inv_T, make_T, rpy_to_R
from skyeye_core.geometry.frames import R_BASE_CAM_OPTICAL
from skyeye_core.sim import SimConfig, simulate_drive

__all__ = ["record_drive", "simulate", "DEPTH_FORMATS", "depth_to_16uc1", "recorded_T_base_cam"]

DEPTH_FORMATS = ("32FC1", "16UC1")


def depth_to_16uc1(depth_m: np.ndarray) -> np.ndarray:
    """Metres (H, W) float -> uint16 millimetres (rounded; 0 stays 0; beyond 65.535 m -> 0)."""
    mm = np.round(np.asarray(depth_m, dtype=np.float64) * 1000.0)
    return np.where((mm > 0) & (mm <= 65535), mm, 0).astype(np.uint16)


def recorded_T_base_cam(T_base_cam: np.ndarray, pitch_error_deg: float) -> np.ndarray:
    """``T_base_cam`` (4, 4) pitched by a further ``pitch_error_deg`` (positive = down, as ``pitch_deg``) about
    base_link's y axis, translation kept: ``R' = R_y(E) @ R``, the pose :func:`make_T_base_cam` gives for pitch + E."""
    T = np.array(T_base_cam, dtype=np.float64)
    if pitch_error_deg:
        T[:3, :3] = rpy_to_R(0.0, np.deg2rad(float(pitch_error_deg)), 0.0) @ T[:3, :3]
    return T


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not overwrite:
        raise InputError(f"{out}: output exists already; pass --overwrite to replace it")
    parent = out.parent
    if not parent.is_dir():
        raise InputError(f"{out}: parent directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{out}: parent directory {parent} is not writable")
    try:  # access() says yes to root everywhere: try it (before spending time on rendering)
        os.rmdir(tempfile.mkdtemp(prefix=f".{out.name}.probe.", dir=parent))
    except OSError as exc:
        raise InputError(f"{out}: cannot write into {parent} ({exc.strerror})") from None


def record_drive(out: str | Path, num_frames: int, image_wh: tuple[int, int], seed: int, pitch_deg: float = 0.0,
                 compressed: bool = False, depth_format: str = "32FC1", overwrite: bool = False,
                 config: SimConfig | None = None, topic_map=None, jpeg_quality: int = 90, progress: bool = False,
                 tf_pitch_error_deg: float = 0.0) -> dict:
    """Simulate ``num_frames`` frames of the town ``seed`` and write them to the bag ``out``.

    ``tf_pitch_error_deg`` E records ``/tf_static`` with the camera pitched by ``pitch_deg + E`` (positive = further
    down) about base_link's y axis, same translation, while rendering at ``pitch_deg``: images, labels, depth and BEV
    GT are those of a run without it.

    Returns a summary dict: path, frames, image_wh, K, frames_per_s (render + encode + write,
    after world generation), T_base_cam (the true one), T_base_cam_recorded (the one in /tf_static), topics
    {name: count} and the FV / BEV class histograms (pixel / cell counts per class id, 255 included).
    """
    from skyeye_ros.bag import BagWriter, load_topic_map
    from skyeye_ros.bag import messages as M
    from skyeye_ros.convert import bev_to_occupancy_fields

    out = Path(out)
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"depth_format: expected one of {DEPTH_FORMATS}, got {depth_format!r}")
    if not (np.isfinite(tf_pitch_error_deg) and abs(tf_pitch_error_deg) <= 45.0):
        raise InputError(f"tf_pitch_error_deg: expected a finite angle within +-45 degrees, got {tf_pitch_error_deg}")
    _check_out(out, overwrite)
    drive = simulate_drive(seed, num_frames, image_wh, pitch_deg=pitch_deg, config=config)
    tm = topic_map if topic_map is not None and not isinstance(topic_map, (str, Path)) else load_topic_map(topic_map)
    cam, base = tm.camera_frame, tm.base_frame
    W, H = drive.image_wh
    image_topic = tm.image_compressed if compressed else tm.image
    for role, topic in (("image_compressed" if compressed else "image", image_topic), ("camera_info", tm.camera_info),
                        ("fv_semantic", tm.fv_semantic), ("odometry", tm.odometry), ("extrinsics", tm.extrinsics),
                        ("depth_gt", tm.depth_gt), ("bev_gt", tm.bev_gt)):
        if topic is None:
            raise InputError(f"topic map {tm.source or 'default'}: role {role} is null; the simulator writes every role")
    # BEV GT lies on the levelled camera frame (see skyeye_core.sim.bev_gt): express it in the optical frame.
    T_base_level = make_T(R_BASE_CAM_OPTICAL, drive.T_base_cam[:3, 3])
    T_cam_level = inv_T(drive.T_base_cam) @ T_base_level
    T_recorded = recorded_T_base_cam(drive.T_base_cam, tf_pitch_error_deg)
    fv_hist = np.zeros(256, np.int64)
    bev_hist = np.zeros(256, np.int64)
    custom = {"skyeye.sim.seed": str(seed), "skyeye.sim.frames": str(num_frames), "skyeye.sim.size": f"{W}x{H}",
              "skyeye.sim.pitch_deg": repr(float(pitch_deg)), "skyeye.sim.depth_format": depth_format,
              "skyeye.sim.compressed": str(bool(compressed))}
    if tf_pitch_error_deg:  # only then: a run without the option stays byte-identical to earlier versions
        custom["skyeye.sim.tf_pitch_error_deg"] = repr(float(tf_pitch_error_deg))
    frames = drive.frames()
    if progress:
        from skyeye_core.progress import progress as progress_bar

        frames = progress_bar(frames, total=num_frames, desc="simulate", unit="frame")
    t_start = time.perf_counter()
    with BagWriter(out, overwrite=overwrite, custom_data=custom) as bag:
        for fr in frames:
            t = fr.stamp_ns
            if fr.index == 0:
                bag.write(tm.extrinsics, M.MSGTYPE_TF, M.tf_message([(T_recorded, base, cam, t)]), t)
            bag.write(tm.camera_info, M.MSGTYPE_CAMERA_INFO, M.camera_info_msg(drive.K, W, H, t, cam), t)
            if compressed:
                bag.write(image_topic, M.MSGTYPE_COMPRESSED_IMAGE, M.compressed_image_msg(fr.rgb, t, cam, "jpeg", jpeg_quality), t)
            else:
                bag.write(image_topic, M.MSGTYPE_IMAGE, M.image_msg(fr.rgb, "rgb8", t, cam), t)
            bag.write(tm.fv_semantic, M.MSGTYPE_IMAGE, M.image_msg(fr.fv_labels, "mono8", t, cam), t)
            depth = fr.depth_m if depth_format == "32FC1" else depth_to_16uc1(fr.depth_m)
            bag.write(tm.depth_gt, M.MSGTYPE_IMAGE, M.image_msg(depth, depth_format, t, cam), t)
            bag.write(tm.odometry, M.MSGTYPE_ODOMETRY, M.odometry_msg(fr.T_odom_base, t, "odom", base, fr.twist_linear, fr.twist_angular), t)
            fields = bev_to_occupancy_fields(fr.bev_gt, drive.grid, T_cam_level, drive.camera_height_m)
            bag.write(tm.bev_gt, M.MSGTYPE_OCCUPANCY_GRID, M.occupancy_grid_msg(fields, t, cam), t)
            fv_hist += np.bincount(fr.fv_labels.ravel(), minlength=256)
            bev_hist += np.bincount(fr.bev_gt.ravel(), minlength=256)
        counts = dict(bag.counts)
    elapsed = time.perf_counter() - t_start
    return {"path": str(out), "frames": int(num_frames), "image_wh": [W, H], "K": drive.K.tolist(),
            "frames_per_s": round(num_frames / max(elapsed, 1e-9), 3),
            "T_base_cam": drive.T_base_cam.tolist(), "T_base_cam_recorded": T_recorded.tolist(), "topics": counts,
            "fv_histogram": {int(i): int(c) for i, c in enumerate(fv_hist) if c},
            "bev_histogram": {int(i): int(c) for i, c in enumerate(bev_hist) if c}}


simulate = record_drive  # the library function behind ``skyeye simulate`` (same name as the sub-command)
