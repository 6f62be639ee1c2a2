"""Step 4, static densify: orthographic votes on the BEV grid, majority per cell, closing that fills empty cells.

Points in the grid frame (the t0 camera frame; x right, y down, z forward) drop y and fall in BEV cell
``(iz, ix)`` of the tensor view. Only points with ``y_min <= y < y_max`` of the grid count. Each cell takes the class
with the most votes; ties go to the higher ``priority`` class (building > sidewalk > terrain > road by default).
Per class, a morphological closing (OpenCV, square kernel) then fills cells that got no vote; where two classes'
closings claim one empty cell the higher priority wins. Observed cells are never overwritten.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..classes import IGNORE_ID
from ..geometry import GridSpec

__all__ = ["cell_index", "bev_cells", "vote_counts", "majority_labels", "close_fill", "rasterise_points"]


def cell_index(points: np.ndarray, grid: GridSpec) -> np.ndarray:
    """Flat tensor-view cell ``iz * X + ix`` (N,) int64 of each point (x, y, z in the grid frame), -1 outside.

    Cells as :meth:`GridSpec.bev_cell_of` (floor of the offset from the near-left corner); points outside
    ``y_min <= y < y_max`` are outside too.
    """
    nz, nx = grid.bev_shape_zx
    inv = np.float32(1.0 / grid.bev_cell_m)
    fx = (points[:, 0] - np.float32(grid.x_min_m)) * inv
    fz = (points[:, 2] - np.float32(grid.z_min_m)) * inv
    y = points[:, 1]
    inside = (fx >= 0) & (fx < nx) & (fz >= 0) & (fz < nz) & (y >= grid.y_min_m) & (y < grid.y_max_m)
    cell = np.full(len(points), -1, dtype=np.int64)
    cell[inside] = fz[inside].astype(np.int64) * nx + fx[inside].astype(np.int64)
    return cell


def bev_cells(points: np.ndarray, grid: GridSpec) -> tuple[np.ndarray, np.ndarray]:
    """Flat tensor-view cell index (M,) int64 of the points inside the grid, and that mask (N,)."""
    cell = cell_index(points, grid)
    inside = cell >= 0
    return cell[inside], inside


def vote_counts(points: np.ndarray, bev_ids: np.ndarray, grid: GridSpec, class_ids: tuple[int, ...],
                cells: np.ndarray | None = None) -> np.ndarray:
    """Votes ``(len(class_ids), Z, X)`` int64: number of points of each class per cell (one vote per point).

    ``cells``: precomputed :func:`cell_index` of ``points`` (saves a pass).
    """
    nz, nx = grid.bev_shape_zx
    lut = np.full(256, -1, dtype=np.int64)
    lut[list(class_ids)] = np.arange(len(class_ids))
    slot = lut[bev_ids]
    cell = cell_index(points, grid) if cells is None else cells
    sel = (slot >= 0) & (cell >= 0)
    key = slot[sel] * (nz * nx) + cell[sel]
    return np.bincount(key, minlength=len(class_ids) * nz * nx).reshape(len(class_ids), nz, nx)


def majority_labels(votes: np.ndarray, class_ids: tuple[int, ...], priority: tuple[int, ...], min_votes: int = 1) -> np.ndarray:
    """Per-cell majority class of ``votes`` (C, Z, X) -> (Z, X) uint8 BEV ids, 255 where fewer than ``min_votes``.

    ``class_ids[c]`` is the BEV id of vote plane c; ``priority`` lists BEV ids, highest first (tie-break).
    """
    order = sorted(range(len(class_ids)), key=lambda k: -list(priority).index(class_ids[k]))  # lowest first
    best = np.zeros(votes.shape[1:], dtype=votes.dtype)
    out = np.full(votes.shape[1:], IGNORE_ID, dtype=np.uint8)
    for k in order:  # ">=": a later (higher-priority) class takes ties
        win = (votes[k] >= best) & (votes[k] >= min_votes)
        best[win] = votes[k][win]
        out[win] = class_ids[k]
    return out


def close_fill(labels: np.ndarray, priority: tuple[int, ...], kernel_cells: int = 5, iterations: int = 2) -> np.ndarray:
    """Fill empty (255) cells of ``labels`` (Z, X) uint8 by a per-class closing; observed cells stay as they are."""
    if iterations == 0 or kernel_cells <= 1:
        return labels.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (kernel_cells, kernel_cells))
    empty = labels == IGNORE_ID
    out = labels.copy()
    for cls in reversed(priority):  # lowest priority first: later (higher) classes overwrite
        mask = (labels == cls).astype(np.uint8)
        if not mask.any():
            continue
        closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel, iterations=iterations)
        out[empty & (closed > 0)] = cls
    return out


def rasterise_points(points: np.ndarray, grid: GridSpec) -> np.ndarray:
    """(Z, X) bool: cells hit by at least one point."""
    nz, nx = grid.bev_shape_zx
    cell, _ = bev_cells(np.asarray(points, dtype=np.float32), grid)
    hit = np.zeros(nz * nx, dtype=bool)
    hit[cell] = True
    return hit.reshape(nz, nx)
