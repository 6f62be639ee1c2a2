"""Occlusion-agnostic BEV ground truth on a GridSpec (tensor view, 255 = unknown).

The BEV grid lies on the ground in the *levelled* camera frame: origin at the camera, z =
the camera's viewing direction projected on the ground, x to its right, y down (gravity). For
a level camera (pitch 0) that is exactly the optical frame. Cell classes: the ground raster
(road, sidewalk, terrain, building footprints) with vehicles, people and bicycles painted on
top as exact rotated rectangles (a cell belongs to an object when its centre lies inside the
object's footprint). Cells outside the camera's horizontal field of view are 255.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from ..classes import FV_TO_BEV, IGNORE_ID
from ..geometry import GridSpec, bev_fov_mask
from ..geometry.frames import levelled_T_odom_cam
from .ground import MATERIAL_FV, GroundRaster
from .objects import Footprints

__all__ = ["levelled_T_odom_cam", "bev_ground_truth"]

_GROUND_BEV_LUT = FV_TO_BEV[MATERIAL_FV]  # raster byte -> BEV class


@lru_cache(maxsize=8)
def _fov_mask(grid: GridSpec, K_key: tuple, image_wh: tuple[int, int]) -> np.ndarray:
    return bev_fov_mask(grid, np.array(K_key).reshape(3, 3), image_wh)


def bev_ground_truth(ground: GroundRaster, footprints: Footprints, T_odom_cam: np.ndarray, grid: GridSpec,
                     K: np.ndarray, image_wh: tuple[int, int]) -> np.ndarray:
    """BEV classes (Z, X) uint8 in the tensor view (row 0 nearest the camera, column 0 leftmost)."""
    T = levelled_T_odom_cam(T_odom_cam)
    right, fwd, c = T[:2, 0], T[:2, 2], T[:2, 3]
    xs, zs = grid.bev_centres_m()
    cell = grid.bev_cell_m
    # World (x, y) of cell (ix, iz) is affine in (ix, iz): one warp of the ground raster.
    x0, z0 = grid.x_min_m + 0.5 * cell, grid.z_min_m + 0.5 * cell
    A = np.array([[right[0] * cell, fwd[0] * cell, c[0] + x0 * right[0] + z0 * fwd[0]],
                  [right[1] * cell, fwd[1] * cell, c[1] + x0 * right[1] + z0 * fwd[1]]])
    bev = cv2.LUT(ground.sample_affine(A, grid.bev_shape_zx), _GROUND_BEV_LUT)
    if len(footprints.yaw):
        rel = footprints.center - c
        fx_ = rel @ right  # lateral (x) of each footprint centre
        fz_ = rel @ fwd  # forward (z)
        heading = np.stack([np.cos(footprints.yaw), np.sin(footprints.yaw)], axis=1)
        ax_x, ax_z = heading @ right, heading @ fwd  # long axis in grid (x, z)
        reach = np.hypot(footprints.half_len, footprints.half_wid)
        nz, nx = grid.bev_shape_zx
        order = np.argsort(-fz_)  # far first, so nearer objects win shared cells
        for i in order:
            if fz_[i] + reach[i] < grid.z_min_m or fz_[i] - reach[i] > grid.z_max_m:
                continue
            if fx_[i] + reach[i] < grid.x_min_m or fx_[i] - reach[i] > grid.x_max_m:
                continue
            ix0 = int(max(np.floor((fx_[i] - reach[i] - grid.x_min_m) / cell), 0))
            ix1 = int(min(np.ceil((fx_[i] + reach[i] - grid.x_min_m) / cell) + 1, nx))
            iz0 = int(max(np.floor((fz_[i] - reach[i] - grid.z_min_m) / cell), 0))
            iz1 = int(min(np.ceil((fz_[i] + reach[i] - grid.z_min_m) / cell) + 1, nz))
            if ix1 <= ix0 or iz1 <= iz0:
                continue
            dx = xs[ix0:ix1][None, :] - fx_[i]
            dz = zs[iz0:iz1][:, None] - fz_[i]
            along = dx * ax_x[i] + dz * ax_z[i]
            across = -dx * ax_z[i] + dz * ax_x[i]
            inside = (np.abs(along) <= footprints.half_len[i]) & (np.abs(across) <= footprints.half_wid[i])
            bev[iz0:iz1, ix0:ix1][inside] = FV_TO_BEV[footprints.fv_class[i]]
    fov = _fov_mask(grid, tuple(np.asarray(K, dtype=np.float64).ravel().tolist()), tuple(int(v) for v in image_wh))
    bev[~fov] = IGNORE_ID
    return bev
