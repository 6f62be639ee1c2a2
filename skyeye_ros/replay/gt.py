"""BEV ground truth of a bag onto the model grid (the rule of docs/replay.md, the extract's rule).

A GT on the model grid is used as is; a paper-grid GT for a lite-grid model (an exact 2x coarsening) takes the
majority class of each 2 x 2 block, unknown cells not voting, ties to the lowest id, an all-unknown block
unknown: :func:`skyeye_core.labels.downsample_labels`, here by :func:`majority_2x2`, a vectorised form of the
same rule for factor 2 (~15x faster; the tests check both agree), so that scoring stays well under the model's
time per frame. Any other pair of grids is an :class:`InputError` (:func:`skyeye_ros.extract.bev.bev_to_grid`).
"""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import GridSpec

from ..extract.bev import bev_to_grid, grid_of_occupancy

__all__ = ["majority_2x2", "gt_on_grid"]

_IGNORE = 255


def majority_2x2(labels: np.ndarray) -> np.ndarray:
    """(Z/2, X/2) uint8 majority over 2 x 2 blocks of a (Z, X) uint8 id map (255 = unknown, does not vote)."""
    z, x = labels.shape
    if z % 2 or x % 2:
        raise ValueError(f"majority_2x2: {labels.shape} is not divisible by 2")
    v = [labels[i::2, j::2].astype(np.int16) for i in (0, 1) for j in (0, 1)]  # the 4 members of every block
    best = np.zeros(v[0].shape, np.int16)
    for k in range(4):
        votes = sum((v[k] == v[m]) for m in range(4) if m != k) + 1
        votes[v[k] == _IGNORE] = 0
        # score = votes * 256 + (255 - id): most votes first, then the lowest id; the id is recovered from it
        np.maximum(best, votes.astype(np.int16) * 256 + (255 - v[k]), out=best)
    return (255 - (best & 255)).astype(np.uint8)


def gt_on_grid(bev_zx: np.ndarray, info: dict, grid: GridSpec) -> np.ndarray:
    """(Z, X) uint8 tensor-view GT (255 unknown) on ``grid`` from ``occupancy_to_bev`` output; InputError if it cannot."""
    from skyeye_core.geometry import NAMED_GRIDS

    labels = np.asarray(bev_zx).view(np.uint8)
    src = NAMED_GRIDS[grid_of_occupancy(info)]
    if src == grid:
        return np.ascontiguousarray(labels)
    try:
        twice_as_fine = src.coarsened(2) == grid
    except ValueError:  # odd voxel counts: not a 2x grid
        twice_as_fine = False
    if twice_as_fine:
        return majority_2x2(labels)
    try:
        return bev_to_grid(labels, info, grid)
    except InputError as exc:
        raise InputError(f"{exc}; expected BEV GT on the model grid or one exactly twice as fine") from None
