"""BEV ground truth from an OccupancyGrid onto the extract's grid.

The grid of a BEV GT message is recognised from its resolution and size (``paper`` or
``lite``, :data:`skyeye_core.model.config.NAMED_GRIDS` extents); a GT twice as fine as the
extract grid is downsampled by a majority vote over 2 x 2 cells (unknown cells do not vote).
"""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import LITE_GRID, PAPER_GRID, R_CAM_OCCGRID, GridSpec

__all__ = ["NAMED_GRIDS", "grid_of_occupancy", "downsample_labels", "bev_to_grid"]

NAMED_GRIDS: dict[str, GridSpec] = {"paper": PAPER_GRID, "lite": LITE_GRID}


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


def downsample_labels(labels: np.ndarray, factor: int, num_classes: int = 256, ignore: int = 255) -> np.ndarray:
    """Majority vote over ``factor x factor`` blocks of a (Z, X) uint8 id map (ties: lowest id).

    Cells equal to ``ignore`` do not vote; an all-``ignore`` block stays ``ignore``.
    """
    z, x = labels.shape
    if z % factor or x % factor:
        raise ValueError(f"downsample_labels: {labels.shape} not divisible by {factor}")
    blocks = labels.reshape(z // factor, factor, x // factor, factor).transpose(0, 2, 1, 3).reshape(z // factor, x // factor, -1)
    ids = np.unique(labels)
    ids = ids[ids != ignore]
    out = np.full(blocks.shape[:2], ignore, dtype=np.uint8)
    best = np.zeros(blocks.shape[:2], dtype=np.int64)
    for c in ids:  # ascending: strict > keeps the lowest id on ties
        n = np.sum(blocks == c, axis=2)
        better = n > best
        out[better] = c
        best[better] = n[better]
    return out


def bev_to_grid(bev_zx: np.ndarray, info: dict, grid: GridSpec) -> np.ndarray:
    """(Z, X) uint8 tensor-view GT (255 unknown) on ``grid``; InputError when it cannot be."""
    src = NAMED_GRIDS[grid_of_occupancy(info)]
    if src == grid:
        return np.ascontiguousarray(bev_zx)
    if src == PAPER_GRID and grid == LITE_GRID:
        return downsample_labels(np.asarray(bev_zx, np.uint8), 2)
    raise InputError(f"bev_gt is on a {src.bev_shape_zx} grid; cannot convert to the extract grid {grid.bev_shape_zx}")
