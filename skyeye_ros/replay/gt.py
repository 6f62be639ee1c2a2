"""BEV ground truth of a bag onto the model grid (the rule of docs/replay.md, the extract's and evaluate's rule).

A GT on the model grid is used as is; a GT on a grid exactly f times finer (paper-grid GT for a lite-grid model:
f = 2) takes the majority class of each f x f block, unknown cells not voting, ties to the lowest id, an all-unknown
block unknown; any other pair of grids is an :class:`InputError`. The one owner of the rule is
:func:`skyeye_core.labels.gt_reduction` (through :func:`skyeye_ros.extract.bev.bev_to_grid`); the first reduced GT of
a process prints a one-line notice on stderr.
"""

from __future__ import annotations

import sys

import numpy as np

from skyeye_core.geometry import NAMED_GRIDS, GridSpec
from skyeye_core.labels import gt_reduction

from ..extract.bev import bev_to_grid, grid_of_occupancy

__all__ = ["gt_on_grid"]

_NOTIFIED: set[str] = set()


def gt_on_grid(bev_zx: np.ndarray, info: dict, grid: GridSpec) -> np.ndarray:
    """(Z, X) uint8 tensor-view GT (255 unknown) on ``grid`` from ``occupancy_to_bev`` output; InputError if it cannot."""
    labels = np.asarray(bev_zx).view(np.uint8)
    red = gt_reduction(NAMED_GRIDS[grid_of_occupancy(info)], grid, where="bev_gt")
    if red.applied and (line := red.notice("replay")) not in _NOTIFIED:
        _NOTIFIED.add(line)
        print(line, file=sys.stderr)
    return bev_to_grid(labels, info, grid)
