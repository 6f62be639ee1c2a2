"""BEV ground truth of a bag onto the model grid (the rule of docs/replay.md, the extract's rule).

A GT on the model grid is used as is; a paper-grid GT for a lite-grid model (an exact 2x coarsening) takes the
majority class of each 2 x 2 block, unknown cells not voting, ties to the lowest id, an all-unknown block
unknown: :func:`skyeye_core.labels.downsample_labels` (vectorised over the block members, so that scoring stays
well under the model's time per frame). Any other pair of grids is an :class:`InputError` (:func:`skyeye_ros.extract.bev.bev_to_grid`).
"""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import GridSpec
from skyeye_core.labels import downsample_labels

from ..extract.bev import bev_to_grid, grid_of_occupancy

__all__ = ["gt_on_grid"]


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
        return downsample_labels(labels, 2)
    try:
        return bev_to_grid(labels, info, grid)
    except InputError as exc:
        raise InputError(f"{exc}; expected BEV GT on the model grid or one exactly twice as fine") from None
