"""Step 3, dynamic filter: keep dynamic-class points only where they agree with the t0 FV labels.

A point of a dynamic class (person, two-wheeler, car, truck) in the t0 camera frame is kept when it projects
inside the t0 image onto a pixel whose FV label maps to the same BEV class. With ``depth_rel`` set, it must also
lie within that fraction of the t0 depth at that pixel (``|z - D0| < depth_rel * D0``). Points of a car that moved
between frames land on road or elsewhere in I0 and are removed. Static-class points are always kept.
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
    dynamic_ids: tuple[int, ...] = BEV_DYNAMIC,
) -> np.ndarray:
    """Keep mask (N,) bool of the points that pass the t0 consistency check.

    Args:
        points_cam0: (N, 3) points in the t0 camera optical frame, metres.
        bev_ids: (N,) BEV ids of the points.
        fv_labels0: (H, W) uint8 FV label image of t0 (255 = unlabelled).
        K: (3, 3) intrinsics of that image.
        depth0_m: (H, W) t0 z-depth (needed only with ``depth_rel``; 0 = unknown -> the check passes).
        depth_rel: relative depth tolerance, or None for the label check alone.
    """
    keep = np.ones(len(points_cam0), dtype=bool)
    dyn = np.isin(bev_ids, np.asarray(dynamic_ids, dtype=bev_ids.dtype))
    if not dyn.any():
        return keep
    p = np.asarray(points_cam0[dyn], dtype=np.float64)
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
    if depth_rel is not None:
        if depth0_m is None:
            raise ValueError("dynamic_consistency_mask: depth_rel needs depth0_m")
        d0 = depth0_m[rowc, colc].astype(np.float64)
        known = d0 > 0
        ok &= ~known | (np.abs(z - d0) < depth_rel * np.where(known, d0, 1.0))
    keep[dyn] = ok
    return keep
