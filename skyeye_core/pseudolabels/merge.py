"""Step 7, merge: dynamic layer over the static map, outside the field of view -> 255.

Also the dynamic layers of the Table 3 ablations that skip the boxes: the cells hit by (clustered or all)
consistent dynamic points, densified by the same closing as the static classes.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..classes import IGNORE_ID
from ..geometry import GridSpec
from .densify import rasterise_points

__all__ = ["merge_layers", "paint_point_cells", "DYNAMIC_PAINT_ORDER"]

# Larger objects first so a person next to a car stays visible.
DYNAMIC_PAINT_ORDER = ("truck", "car", "two_wheeler", "person")


def paint_point_cells(
    out_zx: np.ndarray, points: np.ndarray, bev_id: int, grid: GridSpec, kernel_cells: int = 5, iterations: int = 2
) -> np.ndarray:
    """Paint the (closed) cells hit by ``points`` (N, 3, grid frame) with ``bev_id`` into ``out_zx`` in place."""
    if len(points) == 0:
        return out_zx
    mask = rasterise_points(points, grid).astype(np.uint8)
    if iterations > 0 and kernel_cells > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (kernel_cells, kernel_cells))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel, iterations=iterations)
    out_zx[mask > 0] = bev_id
    return out_zx


def merge_layers(static_zx: np.ndarray, dynamic_zx: np.ndarray, fov_mask_zx: np.ndarray | None = None) -> np.ndarray:
    """Pseudolabel (Z, X) uint8: ``dynamic_zx`` where it is not 255, else ``static_zx``; 255 outside the FOV mask."""
    if static_zx.shape != dynamic_zx.shape:
        raise ValueError(f"merge_layers: static {static_zx.shape} and dynamic {dynamic_zx.shape} differ")
    out = np.where(dynamic_zx != IGNORE_ID, dynamic_zx, static_zx).astype(np.uint8)
    if fov_mask_zx is not None:
        out[~fov_mask_zx] = IGNORE_ID
    return out
