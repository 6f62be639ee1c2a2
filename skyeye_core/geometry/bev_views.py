"""The three views of one BEV map, with exactly one conversion function each.

* tensor ``(Z, X)``: row index z = 0 nearest the camera, column x = 0 at the left edge.
* picture ``(Z, X)``: forward up, left on the left, i.e. rows are reversed z
  (``picture[r, c] = tensor[Z - 1 - r, c]``). BEV PNGs on disk use this view.
* OccupancyGrid ``(height = X, width = Z)``: row-major from cell (0, 0) at ``info.origin``;
  columns run along the grid frame's +x (forward = optical +z), rows along +y
  (left = optical -x). Cell (0, 0) is the near-right corner, so
  ``occ[row, col] = tensor[col, X - 1 - row]``.

The origin pose of the OccupancyGrid in the camera optical frame lays the grid on the ground:
grid +x = optical +z, grid +y = optical -x, grid +z = optical -y, origin position =
optical ``(x_max, camera_height, z_min)``.
"""

from __future__ import annotations

import numpy as np

from .grid import GridSpec
from .se3 import R_to_quat, make_T

__all__ = [
    "tensor_to_picture",
    "picture_to_tensor",
    "tensor_to_occupancy",
    "occupancy_to_tensor",
    "R_CAM_OCCGRID",
    "T_cam_occgrid",
    "occgrid_origin_quat_xyzw",
]

# Columns are the occupancy-grid axes expressed in the optical frame.
R_CAM_OCCGRID = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def tensor_to_picture(bev_zx: np.ndarray) -> np.ndarray:
    """Tensor view ``(Z, X, ...)`` -> picture view ``(Z, X, ...)`` (forward up)."""
    return np.ascontiguousarray(bev_zx[::-1])


def picture_to_tensor(picture: np.ndarray) -> np.ndarray:
    """Picture view ``(Z, X, ...)`` -> tensor view ``(Z, X, ...)``."""
    return np.ascontiguousarray(picture[::-1])


def tensor_to_occupancy(bev_zx: np.ndarray) -> np.ndarray:
    """Tensor view ``(Z, X)`` -> OccupancyGrid 2-D layout ``(rows = X, cols = Z)``."""
    return np.ascontiguousarray(bev_zx.T[::-1])


def occupancy_to_tensor(occ_rows_cols: np.ndarray) -> np.ndarray:
    """OccupancyGrid 2-D layout ``(rows = X, cols = Z)`` -> tensor view ``(Z, X)``."""
    return np.ascontiguousarray(occ_rows_cols[::-1].T)


def T_cam_occgrid(grid: GridSpec, camera_height_m: float) -> np.ndarray:
    """Pose (4, 4) of the OccupancyGrid origin (corner of cell (0, 0)) in the camera optical frame.

    The camera is ``camera_height_m`` above the ground (optical +y points down to it).
    """
    return make_T(R_CAM_OCCGRID, [grid.x_max_m, camera_height_m, grid.z_min_m])


def occgrid_origin_quat_xyzw() -> np.ndarray:
    """Quaternion (x, y, z, w) of :data:`R_CAM_OCCGRID`."""
    return R_to_quat(R_CAM_OCCGRID)
