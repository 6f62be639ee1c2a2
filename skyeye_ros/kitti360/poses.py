"""KITTI-360 pose and time files, and the odometry track written to the bag.

Formats (official devkit, helpers/project.py and devkits/convertOxtsPose/python/data.py):

* ``data_poses/<seq>/poses.txt``: one line per *posed* frame, ``frame r11 r12 r13 t1 r21 ... t3``:
  the frame index and the 3x4 row-major ``T_world_pose`` (pose frame -> world). Frames where the
  vehicle stands still, and the first frames of a drive, have no line.
* ``data_poses/<seq>/cam0_to_world.txt``: ``frame`` + 16 values, the 4x4 row-major pose of the
  rectified camera 0 in the world, for the same frames (used as a cross-check only).
* ``data_2d_raw/<seq>/image_00/timestamps.txt``: line k = capture time of frame k,
  ``YYYY-MM-DD HH:MM:SS.fffffffff``, no time zone: read as UTC.

The odom frame is the world frame moved to the first written frame: its origin is that frame's
base_link origin and its x axis that frame's heading, with the world's (gravity-aligned) z up.
"""

from __future__ import annotations

import calendar
import re
from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import interpolate_T, inv_T, make_T

from .calib import nearest_rotation

__all__ = ["read_poses", "read_cam0_to_world", "read_timestamps", "assign_poses", "odom_origin",
           "interpolate_between", "world_to_odom", "twists_from_poses", "POSED", "INTERPOLATED", "NO_POSE", "OUTSIDE"]

POSED, INTERPOLATED, NO_POSE, OUTSIDE = "posed", "interpolated", "no_pose", "outside_posed_range"

_STAMP = re.compile(r"(\d{4})-(\d{2})-(\d{2})[ T](\d{2}):(\d{2}):(\d{2})(?:\.(\d{1,9}))?")


def _read_matrix_lines(path: Path, values: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: missing; expected the KITTI-360 {what} (data_poses.zip)")
    frames: list[int] = []
    mats: list[np.ndarray] = []
    with open(path, errors="replace") as fh:
        for n, line in enumerate(fh, start=1):
            parts = line.split()
            if not parts:
                continue
            if len(parts) != 1 + values:
                raise InputError(f"{path} line {n}: {len(parts)} fields; expected a frame index and {values} numbers")
            try:
                frame = int(parts[0])
                vals = np.array([float(v) for v in parts[1:]], dtype=np.float64)
            except ValueError:
                raise InputError(f"{path} line {n}: {line.strip()[:60]!r} is not a frame index and {values} numbers") from None
            if frame < 0 or not np.all(np.isfinite(vals)):
                raise InputError(f"{path} line {n}: negative frame index or non-finite value")
            if frames and frame <= frames[-1]:
                raise InputError(f"{path} line {n}: frame {frame} after frame {frames[-1]}; expected increasing frames")
            T = np.eye(4)
            T[: values // 4, :] = vals.reshape(-1, 4)
            if values == 16 and not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
                raise InputError(f"{path} line {n}: last matrix row {T[3].tolist()}; expected 0 0 0 1")
            try:
                T[:3, :3] = nearest_rotation(T[:3, :3], f"{path} line {n}")
            except InputError as exc:
                raise InputError(str(exc)) from None
            frames.append(frame)
            mats.append(T)
    if not frames:
        raise InputError(f"{path}: no pose line; expected lines of a frame index and {values} numbers")
    return np.asarray(frames, dtype=np.int64), np.stack(mats)


def read_poses(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(frames (N,) int64, T_world_pose (N, 4, 4))`` of ``poses.txt`` (InputError naming file and line)."""
    return _read_matrix_lines(path, 12, "vehicle poses poses.txt")


def read_cam0_to_world(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(frames (N,) int64, T_world_rect (N, 4, 4))`` of ``cam0_to_world.txt``."""
    return _read_matrix_lines(path, 16, "camera poses cam0_to_world.txt")


def read_timestamps(path: Path) -> np.ndarray:
    """(N,) int64 nanoseconds since the epoch, line k = frame k; the text is read as UTC."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: missing; expected the image timestamps (data_timestamps_perspective.zip)")
    out: list[int] = []
    with open(path, errors="replace") as fh:
        for n, line in enumerate(fh, start=1):
            s = line.strip()
            if not s:
                continue
            m = _STAMP.fullmatch(s)
            if not m:
                raise InputError(f"{path} line {n}: {s[:40]!r}; expected 'YYYY-MM-DD HH:MM:SS.fffffffff'")
            y, mo, d, h, mi, sec = (int(g) for g in m.groups()[:6])
            frac = (m.group(7) or "").ljust(9, "0")
            try:
                whole = calendar.timegm((y, mo, d, h, mi, sec, 0, 0, 0))
            except (ValueError, OverflowError):
                raise InputError(f"{path} line {n}: {s!r} is not a valid date and time") from None
            out.append(whole * 1_000_000_000 + int(frac))
    return np.asarray(out, dtype=np.int64)


def assign_poses(frames: np.ndarray, stamps_ns: np.ndarray, pose_frames: np.ndarray, T_world_pose: np.ndarray,
                 interpolate: bool = True) -> tuple[list[str], np.ndarray]:
    """Pose of every image frame: its own line, SLERP between posed neighbours, or none.

    Args:
        frames: (F,) image frame indices (increasing).
        stamps_ns: capture time of every frame of the sequence, indexed by frame (timestamps.txt).
        pose_frames: (N,) increasing frames of poses.txt; T_world_pose: (N, 4, 4).
        interpolate: False drops unposed frames instead of interpolating them.
    Returns:
        ``(status per frame, T_world_pose (F, 4, 4))``: status POSED, INTERPOLATED (translation linear and
        rotation SLERP in capture time between the posed frames before and after; in frame index where a
        neighbour has no timestamp), NO_POSE (unposed and ``interpolate`` False) or OUTSIDE (before the
        first or after the last posed frame). The pose of a dropped frame is NaN.
    """
    frames = np.asarray(frames, dtype=np.int64)
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    pose_frames = np.asarray(pose_frames, dtype=np.int64)
    out = np.full((len(frames), 4, 4), np.nan)
    status: list[str] = []
    for j, f in enumerate(frames):
        i = int(np.searchsorted(pose_frames, f))
        if i < len(pose_frames) and pose_frames[i] == f:
            out[j] = T_world_pose[i]
            status.append(POSED)
        elif i == 0 or i >= len(pose_frames):
            status.append(OUTSIDE)
        elif not interpolate:
            status.append(NO_POSE)
        else:
            fa, fb = int(pose_frames[i - 1]), int(pose_frames[i])
            if fb < len(stamps_ns) and f < len(stamps_ns):
                ta, tb, t = int(stamps_ns[fa]), int(stamps_ns[fb]), int(stamps_ns[f])
            else:
                ta, tb, t = fa, fb, int(f)
            out[j] = interpolate_between(T_world_pose[i - 1], T_world_pose[i], ta, tb, t)
            status.append(INTERPOLATED)
    return status, out


def interpolate_between(T0: np.ndarray, T1: np.ndarray, t0_ns: int, t1_ns: int, t_ns: int) -> np.ndarray:
    """Pose at ``t_ns`` between ``T0`` at ``t0_ns`` and ``T1`` at ``t1_ns`` (linear translation, SLERP rotation)."""
    alpha = 0.0 if t1_ns == t0_ns else (t_ns - t0_ns) / (t1_ns - t0_ns)
    return interpolate_T(T0, T1, float(alpha))


def odom_origin(T_world_base: np.ndarray) -> np.ndarray:
    """``T_world_odom`` (4, 4): the world frame moved to ``T_world_base`` (origin there, x = its heading, z up)."""
    T = np.asarray(T_world_base, dtype=np.float64)
    fwd = T[:3, 0].copy()
    fwd[2] = 0.0
    if np.linalg.norm(fwd) < 1e-6:
        fwd = np.array([1.0, 0.0, 0.0])
    fwd /= np.linalg.norm(fwd)
    z = np.array([0.0, 0.0, 1.0])
    return make_T(np.stack([fwd, np.cross(z, fwd), z], axis=1), T[:3, 3])


def world_to_odom(T_world_odom: np.ndarray, T_world_x: np.ndarray) -> np.ndarray:
    """``T_odom_x = inv(T_world_odom) @ T_world_x``."""
    return inv_T(T_world_odom) @ np.asarray(T_world_x, dtype=np.float64)


def twists_from_poses(T_odom_base: np.ndarray, stamps_ns: np.ndarray, max_gap_s: float = 0.5
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame twist of each pose by central differences (one-sided at the ends and next to gaps).

    Args:
        T_odom_base: (N, 4, 4) poses; stamps_ns: (N,) their times.
        max_gap_s: neighbours further apart than this are not differenced (zero twist when both are).
    Returns:
        ``(linear (N, 3) m/s, angular (N, 3) rad/s)`` in base_link, as nav_msgs/Odometry carries them.
    """
    T = np.asarray(T_odom_base, dtype=np.float64)
    t = np.asarray(stamps_ns, dtype=np.int64)
    n = len(T)
    lin, ang = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(n):
        a = k - 1 if k > 0 and (t[k] - t[k - 1]) * 1e-9 <= max_gap_s else k
        b = k + 1 if k + 1 < n and (t[k + 1] - t[k]) * 1e-9 <= max_gap_s else k
        if a == b:
            continue
        dt = (t[b] - t[a]) * 1e-9
        R = T[k, :3, :3]
        lin[k] = R.T @ (T[b, :3, 3] - T[a, :3, 3]) / dt
        dR = T[a, :3, :3].T @ T[b, :3, :3]
        angle = np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0))
        axis = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        s = np.linalg.norm(axis)
        ang[k] = axis / s * angle / dt if s > 1e-12 else 0.0
    return lin, ang
