"""IPM baseline of the paper's Table 1: the flat-world back-projection of the FV labels into the BEV grid.

Each BEV cell's centre is put on the ground plane and projected into the FV label image (a dense homography warp:
the ground plane maps to the image by one 3x3 homography); the cell takes the BEV class of the FV label at the
nearest pixel (FV->BEV map of :mod:`skyeye_core.classes`: vegetation, sky and ignore become 255). Vertical structures
(buildings, cars) smear along their rays, as in the paper.

Frames (DESIGN.md section 4): the BEV grid lies on the ground in the *levelled* camera frame
(:func:`skyeye_core.geometry.levelled_T_odom_cam` applied to the mounting ``T_base_cam``, i.e. the vehicle base is
taken as level); for a camera with no pitch or roll that is the optical frame. The ground is ``z_base = 0``,
``camera_height_m`` above the camera by default ``T_base_cam[2, 3]``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..classes import FV_TO_BEV, IGNORE_ID
from ..geometry import GridSpec, inv_T, levelled_T_odom_cam

__all__ = ["ipm_bev", "ipm_pixel_map", "ground_homography"]


def ground_homography(K: np.ndarray, T_base_cam: np.ndarray, camera_height_m: float | None = None) -> np.ndarray:
    """Homography (3, 3) from ground-plane coordinates ``(x_m, z_m, 1)`` of the levelled grid frame to pixels.

    Args:
        K: (3, 3) intrinsics of the label image.
        T_base_cam: (4, 4) camera optical frame -> vehicle base (z up).
        camera_height_m: camera height above the ground; None = ``T_base_cam[2, 3]``.
    Returns:
        H with ``[u w, v w, w] = H @ [x, z, 1]`` (w = depth along the optical axis, > 0 in front of the camera).
    """
    T_base_cam = np.asarray(T_base_cam, dtype=np.float64)
    h = float(T_base_cam[2, 3]) if camera_height_m is None else float(camera_height_m)
    if not h > 0:
        raise ValueError(f"ipm_bev: camera height must be > 0 m above the ground, got {h}")
    T_cam_grid = inv_T(T_base_cam) @ levelled_T_odom_cam(T_base_cam)  # levelled grid frame -> optical frame
    R, t = T_cam_grid[:3, :3], T_cam_grid[:3, 3]
    # Ground point of cell (x, z) in the grid frame: (x, h, z) (grid y points down, the camera is h above ground).
    P = np.stack([R[:, 0], R[:, 2], R[:, 1] * h + t], axis=1)  # (3, 3): camera point = P @ [x, z, 1]
    return np.asarray(K, dtype=np.float64) @ P


@lru_cache(maxsize=16)
def _pixel_map_cached(H_key: bytes, grid: GridSpec, image_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    H = np.frombuffer(H_key, dtype=np.float64).reshape(3, 3)
    xs, zs = grid.bev_centres_m()
    X, Z = np.meshgrid(xs, zs)  # (Z_bev, X_bev)
    uvw = np.einsum("ij,jzx->izx", H, np.stack([X, Z, np.ones_like(X)]))
    w = uvw[2]
    front = w > 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(front, uvw[0] / np.where(front, w, 1.0), -1.0)
        v = np.where(front, uvw[1] / np.where(front, w, 1.0), -1.0)
    hh, ww = image_hw
    # Pixel centres sit on integers: pixel j covers [j - 0.5, j + 0.5).
    ui = np.floor(u + 0.5).astype(np.int64)
    vi = np.floor(v + 0.5).astype(np.int64)
    inside = front & (ui >= 0) & (ui < ww) & (vi >= 0) & (vi < hh)
    flat = np.where(inside, vi * ww + ui, -1)
    flat.setflags(write=False)
    inside.setflags(write=False)
    return flat, inside


def ipm_pixel_map(K: np.ndarray, T_base_cam: np.ndarray, grid: GridSpec, image_hw: tuple[int, int],
                  camera_height_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel index ``v * W + u`` sampled by each BEV cell, and whether it falls inside the image.

    Returns:
        ``(flat (Z, X) int64, -1 outside; inside (Z, X) bool)``; cached per (K, T_base_cam, height, grid, size).
    """
    H = np.ascontiguousarray(ground_homography(K, T_base_cam, camera_height_m))
    return _pixel_map_cached(H.tobytes(), grid, (int(image_hw[0]), int(image_hw[1])))


def ipm_bev(fv_labels: np.ndarray, K: np.ndarray, T_base_cam: np.ndarray, grid: GridSpec,
            camera_height_m: float | None = None) -> np.ndarray:
    """Flat-world BEV of one FV label image.

    Args:
        fv_labels: (H, W) uint8 FV class ids (255 = unlabelled).
        K: (3, 3) intrinsics of that image.
        T_base_cam: (4, 4) camera optical frame -> vehicle base.
        grid: the BEV grid (:class:`skyeye_core.geometry.GridSpec`).
        camera_height_m: override of the camera height above the ground.
    Returns:
        (Z, X) uint8 BEV class ids in the tensor view; 255 where the cell's ground point falls outside the image
        (or behind the camera) and where the sampled FV class has no BEV class (vegetation, sky, ignore).
    """
    fv = np.asarray(fv_labels)
    if fv.ndim != 2:
        raise ValueError(f"ipm_bev: FV labels must be (H, W), got shape {fv.shape}")
    flat, inside = ipm_pixel_map(K, T_base_cam, grid, fv.shape, camera_height_m)
    bev_of_pixel = FV_TO_BEV[fv.astype(np.uint8, copy=False)].reshape(-1)
    out = np.full(flat.shape, IGNORE_ID, dtype=np.uint8)
    out[inside] = bev_of_pixel[flat[inside]]
    return out
