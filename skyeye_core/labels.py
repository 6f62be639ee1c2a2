"""Class-id maps (uint8, 255 = ignore/unknown): pure-numpy helpers shared by every stage.

* :func:`downsample_labels`: majority vote over ``f x f`` blocks.
* :func:`gt_reduction`: the one rule that puts BEV ground truth of one grid onto a model's grid (used by
  ``skyeye evaluate``, ``skyeye replay``, ``skyeye extract`` and ``benchmarks/paper_tables.py``): the same grid is
  used as is; a grid exactly ``f`` times finer (same BEV extents, ``f`` x ``f`` GT cells per model cell, e.g. the
  paper grid for a lite model, f = 2) is reduced by :func:`downsample_labels`; any other pair is an InputError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .geometry import GridSpec

__all__ = ["IGNORE_ID", "downsample_labels", "GtReduction", "gt_reduction", "REDUCTION_RULE"]

IGNORE_ID = 255


def downsample_labels(labels: np.ndarray, factor: int, ignore: int = IGNORE_ID) -> np.ndarray:
    """Majority vote over ``factor x factor`` blocks of a (Z, X) uint8 id map (ties: lowest id).

    Cells equal to ``ignore`` do not vote; an all-``ignore`` block stays ``ignore``.

    Args:
        labels: (Z, X) integer class ids; Z and X divisible by ``factor``.
        factor: block edge in cells (>= 1).
    Returns:
        (Z // factor, X // factor) uint8.
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"downsample_labels: expected a (Z, X) map, got shape {labels.shape}")
    if factor < 1:
        raise ValueError(f"downsample_labels: factor must be >= 1, got {factor}")
    z, x = labels.shape
    if z % factor or x % factor:
        raise ValueError(f"downsample_labels: {labels.shape} not divisible by {factor}")
    if factor * factor <= 16 and 0 <= ignore <= 255 and labels.dtype == np.uint8:
        return _vote_by_members(labels, factor, ignore)
    blocks = labels.reshape(z // factor, factor, x // factor, factor).transpose(0, 2, 1, 3)
    blocks = blocks.reshape(z // factor, x // factor, factor * factor)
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


def _vote_by_members(labels: np.ndarray, factor: int, ignore: int) -> np.ndarray:
    """The same vote, vectorised over blocks: each of the f*f members of a block counts the members equal
    to it; the score ``votes * 256 + (255 - id)`` puts more votes first, then the lower id, and encodes
    the winner's id. An ``ignore`` member scores 0, so an all-ignore block decodes to ``ignore``."""
    members = [labels[i::factor, j::factor].astype(np.int32) for i in range(factor) for j in range(factor)]
    best = np.full(members[0].shape, 255 - ignore, np.int32)  # decodes to ``ignore``
    for mk in members:
        votes = sum((mk == mm).astype(np.int32) for mm in members)
        score = np.where(mk == ignore, 0, votes * 256 + (255 - mk))
        np.maximum(best, score, out=best)
    return (255 - (best & 255)).astype(np.uint8)


REDUCTION_RULE = ("BEV GT on the model grid is used as is; GT on a grid exactly f times finer (e.g. paper-grid GT for "
                  "a lite-grid model, f = 2) is reduced by an f x f majority vote (unknown cells do not vote, ties to "
                  "the lowest class id, an all-unknown block stays unknown); other grids are refused.")
_EXTENT_TOL_M = 1e-6


@dataclass(frozen=True)
class GtReduction:
    """BEV ground truth of ``gt_grid`` onto ``model_grid`` (from :func:`gt_reduction`); call it on a (Z, X) map.

    Attributes:
        factor: GT cells per model cell along each axis (1 = the same grid, used as is).
        gt_grid, model_grid: the two grids.
    """

    factor: int
    gt_grid: GridSpec
    model_grid: GridSpec

    @property
    def applied(self) -> bool:
        """The GT is reduced (``factor`` > 1)."""
        return self.factor > 1

    def __call__(self, gt_zx: np.ndarray) -> np.ndarray:
        """(Z, X) uint8 tensor-view GT on ``gt_grid`` -> (Z', X') on ``model_grid`` (the input itself when factor 1)."""
        gt_zx = np.asarray(gt_zx)
        if gt_zx.shape != self.gt_grid.bev_shape_zx:
            raise InputError(f"BEV GT of shape {gt_zx.shape}, expected {self.gt_grid.bev_shape_zx} (its grid)")
        return gt_zx if self.factor == 1 else downsample_labels(gt_zx, self.factor)

    def notice(self, where: str = "") -> str:
        """One line saying that (and how) the GT is reduced; empty when it is not."""
        if not self.applied:
            return ""
        f = self.factor
        return (f"notice: {where + ': ' if where else ''}BEV GT on a {_shape(self.gt_grid)} grid reduced to the "
                f"model's {_shape(self.model_grid)} grid by a {f}x{f} majority vote (unknown cells do not vote, ties to "
                "the lowest class id)")


def _shape(g: GridSpec) -> str:
    z, x = g.bev_shape_zx
    return f"{z}x{x} ({g.bev_cell_m:.4f} m)"


def gt_reduction(gt_grid: GridSpec, model_grid: GridSpec, where: str = "") -> GtReduction:
    """The reducer of BEV GT on ``gt_grid`` to ``model_grid``; InputError (prefixed ``where``) unless the model grid
    is the GT grid or an exact integer coarsening of it (same BEV extents, cell edge an integer multiple)."""
    if gt_grid == model_grid:
        return GtReduction(1, gt_grid, model_grid)
    (gz, gx), (mz, mx) = gt_grid.bev_shape_zx, model_grid.bev_shape_zx
    f = mz and gz // mz
    same_extents = all(abs(a - b) <= _EXTENT_TOL_M for a, b in (
        (gt_grid.x_min_m, model_grid.x_min_m), (gt_grid.x_max_m, model_grid.x_max_m),
        (gt_grid.z_min_m, model_grid.z_min_m), (gt_grid.z_max_m, model_grid.z_max_m)))
    if f >= 1 and gz == f * mz and gx == f * mx and same_extents:
        return GtReduction(int(f), gt_grid, model_grid)
    raise InputError(f"{where + ': ' if where else ''}the GT's BEV grid {_shape(gt_grid)} over x [{gt_grid.x_min_m:.3f}, "
                     f"{gt_grid.x_max_m:.3f}) z [{gt_grid.z_min_m:.3f}, {gt_grid.z_max_m:.3f}) m cannot be scored on the "
                     f"model's {_shape(model_grid)} grid over x [{model_grid.x_min_m:.3f}, {model_grid.x_max_m:.3f}) "
                     f"z [{model_grid.z_min_m:.3f}, {model_grid.z_max_m:.3f}) m; expected the model's grid or one exactly "
                     "an integer number of times finer over the same extents (skyeye extract --grid)")
