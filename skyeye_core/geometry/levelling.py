"""Levelling a pitched or rolled camera's image: the view of a virtual level camera at the same place.

The BEV ground truth, the pseudolabels and the IPM baseline of a pitched or rolled camera are laid out in the
*levelled* grid frame (:func:`~skyeye_core.geometry.levelled_T_grid_cam`: optical axes, y along gravity, z the
viewing direction on the ground). The network's lifting assumes its grid is the image's optical frame, so a
camera mounted 3 degrees down would put every voxel in the wrong place. A pure rotation of the camera about its
own centre is undone exactly by a homography of the image: the virtual level camera (same centre, same K,
optical frame = grid frame) sees pixel ``q`` where the real camera sees ``H q`` with

    ``H = K @ R_cam_grid @ inv(K)``  (virtual pixel -> real pixel, homogeneous),

``R_cam_grid`` the camera-from-grid rotation (``p_cam = R_cam_grid @ p_grid``). :func:`level_image` resamples
the real image at ``H q`` for every virtual pixel ``q`` (bilinear, pixel centres at integer coordinates as
everywhere in this project); the network then sees a level camera with the same K and its output lies in the
levelled grid, where the GT is. Rows of the virtual view that the real camera does not see (the top rows of a
camera pitched down) repeat the image's edge (sky or road), which a network trained on level cameras copes
with better than black.

Frames: the vehicle base is taken as level (``T_base_cam``, the mounting from /tf_static, plays the role of
``T_odom_cam``), as the BEV GT and IPM do.
"""

from __future__ import annotations

import numpy as np

from .frames import levelled_T_grid_cam
from .se3 import make_T

__all__ = ["R_cam_grid_of_mount", "levelling_rotation", "T_cam_grid_of", "levelling_angles_deg", "needs_levelling",
           "levelling_homography", "level_image"]

#: A mounting rotated less than this from level (pitch and roll, radians) is used as is.
LEVEL_TOL_RAD = 1e-4


def R_cam_grid_of_mount(T_base_cam: np.ndarray) -> np.ndarray:
    """Camera-from-levelled-grid rotation (3, 3) of a camera mounted with ``T_base_cam`` (4, 4, optical -> base).

    Identity for a level camera looking along base +x (or any heading: levelling undoes pitch and roll only).
    """
    T_grid_cam = levelled_T_grid_cam(np.asarray(T_base_cam, dtype=np.float64))
    return T_grid_cam[:3, :3].T.copy()


def levelling_rotation(T_base_cam: np.ndarray | None) -> np.ndarray | None:
    """The rotation (3, 3) to level a camera mounted with ``T_base_cam`` by, or None when there is no mounting or
    it is level within :data:`LEVEL_TOL_RAD` (the one rule evaluate, replay and the node apply)."""
    if T_base_cam is None:
        return None
    R = R_cam_grid_of_mount(T_base_cam)
    return R if needs_levelling(R) else None


def T_cam_grid_of(R_cam_grid: np.ndarray | None) -> np.ndarray:
    """Pose (4, 4) of the model's grid frame in the optical frame: the levelling rotation, identity without."""
    return np.eye(4) if R_cam_grid is None else make_T(R_cam_grid, np.zeros(3))


def levelling_angles_deg(R_cam_grid: np.ndarray) -> tuple[float, float]:
    """``(pitch_down_deg, roll_deg)`` that levelling undoes, for messages: the optical axis below the horizon
    (positive = looking down) and the rotation of the image about it (positive = image x axis dips)."""
    R = np.asarray(R_cam_grid, dtype=np.float64)
    axis_in_grid = R.T @ np.array([0.0, 0.0, 1.0])  # optical z in grid coordinates (grid y = down)
    pitch = np.degrees(np.arcsin(np.clip(axis_in_grid[1], -1.0, 1.0)))
    x_in_grid = R.T @ np.array([1.0, 0.0, 0.0])
    roll = np.degrees(np.arcsin(np.clip(x_in_grid[1], -1.0, 1.0)))
    return float(pitch), float(roll)


def needs_levelling(R_cam_grid: np.ndarray | None, tol_rad: float = LEVEL_TOL_RAD) -> bool:
    """True when ``R_cam_grid`` (3, 3) differs from identity by more than ``tol_rad`` (rotation angle)."""
    if R_cam_grid is None:
        return False
    R = np.asarray(R_cam_grid, dtype=np.float64)
    cos_angle = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    return bool(np.arccos(cos_angle) > tol_rad)


def levelling_homography(K: np.ndarray, R_cam_grid: np.ndarray) -> np.ndarray:
    """``H`` (3, 3) float64 taking a virtual level camera's pixel (homogeneous) to the real camera's pixel.

    Args:
        K: (3, 3) intrinsics of the image (same for both cameras).
        R_cam_grid: (3, 3) camera-from-grid rotation.
    """
    K = np.asarray(K, dtype=np.float64)
    return K @ np.asarray(R_cam_grid, dtype=np.float64) @ np.linalg.inv(K)


def level_image(image: np.ndarray, K: np.ndarray, R_cam_grid: np.ndarray | None) -> np.ndarray:
    """The image a level camera with the same centre and intrinsics would see.

    Args:
        image: (H, W, C) or (H, W) array (uint8 RGB for the network).
        K: (3, 3) intrinsics in pixels of ``image``.
        R_cam_grid: (3, 3) camera-from-grid rotation, or None (no levelling).
    Returns:
        Same shape and dtype; ``image`` itself when no levelling is needed. Bilinear; outside the real
        image the edge pixels repeat.
    """
    if not needs_levelling(R_cam_grid):
        return image
    import cv2

    h, w = image.shape[:2]
    H = levelling_homography(K, R_cam_grid)
    return cv2.warpPerspective(image, H, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REPLICATE)
