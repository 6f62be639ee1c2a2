"""BEV ground truth from an OccupancyGrid onto the extract's grid.

The grid of a BEV GT message is recognised from its resolution and size (``paper`` or
``lite``, :data:`skyeye_core.geometry.NAMED_GRIDS` extents); a GT an integer f times finer than the
extract grid (paper GT, lite extract: f = 2) is reduced by a majority vote over f x f cells (unknown cells
do not vote): :func:`skyeye_core.labels.gt_reduction`, the rule evaluate and replay use too.
"""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import LITE_GRID, NAMED_GRIDS, PAPER_GRID, R_CAM_OCCGRID, GridSpec
from skyeye_core.labels import gt_reduction

__all__ = ["grid_of_occupancy", "bev_to_grid"]


def grid_of_occupancy(info: dict) -> str:
    """Name of the known grid an OccupancyGrid ``info`` (from ``occupancy_to_bev``) is on."""
    R = np.asarray(info["T_frame_occgrid"])[:3, :3]
    # the grid may be levelled (camera pitch/roll undone), but not turned: its forward axis has
    # no optical-x component and stays within 30 degrees of the nominal layout
    angle = np.degrees(np.arccos(np.clip((np.trace(R_CAM_OCCGRID.T @ R) - 1) / 2, -1, 1)))
    if abs(R[0, 0]) > 1e-3 or angle > 30.0:
        raise InputError(f"bev_gt OccupancyGrid origin orientation {np.round(R, 3).tolist()} is not the camera-optical "
                         "ground-plane layout of DESIGN.md section 4 (grid +x = optical +z, optionally levelled)")
    for name, g in NAMED_GRIDS.items():
        if (info["width"], info["height"]) == g.bev_shape_zx and abs(info["resolution"] - g.bev_cell_m) < 1e-5:
            return name
    raise InputError(f"bev_gt OccupancyGrid {info['width']}x{info['height']} cells of {info['resolution']:.6f} m matches "
                     f"no known grid; expected paper {PAPER_GRID.bev_shape_zx} or lite {LITE_GRID.bev_shape_zx}")


def bev_to_grid(bev_zx: np.ndarray, info: dict, grid: GridSpec) -> np.ndarray:
    """(Z, X) uint8 tensor-view GT (255 unknown) on ``grid``; InputError when it cannot be."""
    red = gt_reduction(NAMED_GRIDS[grid_of_occupancy(info)], grid, where="bev_gt")
    return np.ascontiguousarray(red(bev_zx if not red.applied else np.asarray(bev_zx, np.uint8)))
