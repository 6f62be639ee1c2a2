"""Named frames and the few chains every module uses (DESIGN.md section 4).

``cam``: camera optical frame (x right, y down, z forward). ``base``: vehicle body
(x forward, y left, z up). ``odom``: odometry world frame. ``grid``: voxel-grid frame,
the axes of ``cam`` (optionally levelled).
"""

from __future__ import annotations

import numpy as np

from .se3 import inv_T, make_T

__all__ = [
    "R_BASE_CAM_OPTICAL",
    "T_cam_from_base_pose",
    "relative_T_cami_cam0",
    "T_cam0_cami",
    "levelled_T_odom_cam",
    "levelled_T_grid_cam",
]

# Rotation of an optical frame mounted looking along base +x with no pitch/roll:
# optical z = base x, optical x = base -y, optical y = base -z (columns = optical axes in base).
R_BASE_CAM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def T_cam_from_base_pose(T_odom_base: np.ndarray, T_base_cam: np.ndarray) -> np.ndarray:
    """Camera pose ``T_odom_cam = T_odom_base @ T_base_cam`` (4, 4)."""
    return np.asarray(T_odom_base, dtype=np.float64) @ np.asarray(T_base_cam, dtype=np.float64)


def relative_T_cami_cam0(T_odom_cam0: np.ndarray, T_odom_cami: np.ndarray) -> np.ndarray:
    """``T_cami_cam0 = inv(T_odom_cami) @ T_odom_cam0``: carries frame-0 camera points into frame i."""
    return inv_T(T_odom_cami) @ np.asarray(T_odom_cam0, dtype=np.float64)


def T_cam0_cami(T_odom_cam0: np.ndarray, T_odom_cami: np.ndarray) -> np.ndarray:
    """``T_cam0_cami = inv(T_odom_cam0) @ T_odom_cami`` (4, 4): carries frame-i camera points into frame 0.

    The inverse of :func:`relative_T_cami_cam0` for the same two poses.
    """
    return inv_T(T_odom_cam0) @ np.asarray(T_odom_cami, dtype=np.float64)


def levelled_T_odom_cam(T_odom_cam: np.ndarray) -> np.ndarray:
    """Pose (4, 4) of the levelled camera frame in odom: the camera's origin and heading, optical axes,
    y = gravity (odom -z), z = the viewing direction projected on the ground, x = right.

    This is the grid frame of a pitched or rolled camera: the BEV ground truth and the pseudolabels
    are laid out in it. A camera looking straight down uses the image's up direction as forward.
    """
    T = np.asarray(T_odom_cam, dtype=np.float64)
    R = T[:3, :3]
    f = np.array([R[0, 2], R[1, 2], 0.0])
    if np.linalg.norm(f) < 1e-6:
        f = np.array([-R[0, 1], -R[1, 1], 0.0])
    f /= np.linalg.norm(f)
    down = np.array([0.0, 0.0, -1.0])
    return make_T(np.stack([np.cross(down, f), down, f], axis=1), T[:3, 3])


def levelled_T_grid_cam(T_odom_cam: np.ndarray) -> np.ndarray:
    """(4, 4) camera -> levelled grid frame: ``inv(levelled_T_odom_cam(T)) @ T`` (a pure rotation
    for a camera above the ground: the pitch and roll that levelling undoes)."""
    T = np.asarray(T_odom_cam, dtype=np.float64)
    return inv_T(levelled_T_odom_cam(T)) @ T
