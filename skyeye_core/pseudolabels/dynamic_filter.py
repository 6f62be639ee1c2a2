"""Step 3, dynamic filter: keep dynamic-class points only where they agree with the t0 FV labels.

A point of a dynamic class (person, two-wheeler, car, truck) in the t0 camera frame is kept when it projects
inside the t0 image onto a pixel whose FV label maps to the same BEV class (the paper's check). Points of a car that
moved across the view land on road or elsewhere in I0 and are removed. Two optional depth checks against the t0
depth ``D0`` at that pixel:

* ``depth_rel`` (reference table): ``|z - D0| < depth_rel * D0``.
* free space (our addition, on by default): ``D0 - margin <= z <= D0 + behind_m[class]``. A point in front of the
  surface seen at t0 would have hidden it, so it is not there at t0 (a car that moved along the viewing ray, e.g.
  oncoming); a point behind it may be the object's unseen part, but no deeper than the object can be long.

Static-class points are always kept.
"""

from __future__ import annotations

import numpy as np

from ..classes import BEV_DYNAMIC, FV_TO_BEV

__all__ = ["dynamic_consistency_mask"]


def dynamic_consistency_mask(
    points_cam0: np.ndarray,
    bev_ids: np.ndarray,
    fv_labels0: np.ndarray,
    K: np.ndarray,
    *,
    depth0_m: np.ndarray | None = None,
    depth_rel: float | None = None,
    free_space: tuple[float, float] | None = None,
    behind_m: dict[int, float] | None = None,
    dynamic_ids: tuple[int, ...] = BEV_DYNAMIC,
    return_on_surface: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Keep mask (N,) bool of the points that pass the t0 consistency check.

    With ``return_on_surface`` (free-space check only) also returns ``on_surface`` (N,) bool: kept dynamic points
    within the margin of the t0 surface, i.e. confirmed by what t0 saw (used to drop clusters that t0 never saw,
    such as a car hidden behind another car of the same class).

    Args:
        points_cam0: (N, 3) points in the t0 camera optical frame, metres.
        bev_ids: (N,) BEV ids of the points.
        fv_labels0: (H, W) uint8 FV label image of t0 (255 = unlabelled).
        K: (3, 3) intrinsics of that image.
        depth0_m: (H, W) t0 z-depth (needed by the depth checks; 0 = unknown: the relative check passes, the
            free-space check fails, since such a pixel is beyond the depth range).
        depth_rel: relative depth tolerance, or None.
        free_space: ``(margin_m, margin_rel)`` of the free-space check (margin = margin_m + margin_rel * D0), or None.
        behind_m: BEV id -> deepest plausible point behind the t0 surface, metres (free-space check).
    """
    keep = np.ones(len(points_cam0), dtype=bool)
    on_surface = np.zeros(len(points_cam0), dtype=bool)
    dyn = np.isin(bev_ids, np.asarray(dynamic_ids, dtype=bev_ids.dtype))
    if not dyn.any():
        return (keep, on_surface) if return_on_surface else keep
    p = points_cam0[dyn]
    h, w = fv_labels0.shape
    z = p[:, 2]
    ok = z > 1e-3
    zs = np.where(ok, z, 1.0)
    u = K[0, 0] * p[:, 0] / zs + K[0, 1] * p[:, 1] / zs + K[0, 2]
    v = K[1, 1] * p[:, 1] / zs + K[1, 2]
    col = np.floor(u + 0.5).astype(np.int64)
    row = np.floor(v + 0.5).astype(np.int64)
    ok &= (col >= 0) & (col < w) & (row >= 0) & (row < h)
    colc = np.where(ok, col, 0)
    rowc = np.where(ok, row, 0)
    label0 = FV_TO_BEV[fv_labels0[rowc, colc]]
    ok &= label0 == bev_ids[dyn]
    if depth_rel is not None or free_space is not None:
        if depth0_m is None:
            raise ValueError("dynamic_consistency_mask: the depth checks need depth0_m")
        d0 = depth0_m[rowc, colc].astype(np.float64)
        known = d0 > 0
        if depth_rel is not None:
            ok &= ~known | (np.abs(z - d0) < depth_rel * np.where(known, d0, 1.0))
        if free_space is not None:
            lut = np.zeros(256)
            for k, v in (behind_m or {}).items():
                lut[k] = v
            margin = free_space[0] + free_space[1] * d0
            # fails closed: a dynamic pixel without depth (beyond the depth range) confirms nothing
            ok &= known & (z >= d0 - margin) & (z <= d0 + margin + lut[bev_ids[dyn]])
            on_surface[dyn] = ok & (z <= d0 + margin)
    keep[dyn] = ok
    return (keep, on_surface) if return_on_surface else keep

