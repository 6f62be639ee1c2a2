"""Step 1, lift: labelled FV pixels + z-depth -> a semantic point cloud in that frame's camera.

Every labelled pixel ``(u, v)`` with depth ``d`` becomes ``X = d * K^-1 [u, v, 1]^T`` (optical frame, metres),
its FV id mapped to the BEV id (vegetation, sky and ignore dropped). A per-source depth window
``min_depth_m < d <= max_depth_m`` (z-depth, not range) drops far, noisy depth. The ground filter keeps flat-class
points (road, sidewalk, terrain) only within a tolerance of the local ground height, estimated per source frame
as the mode of the flat points' heights in square tiles (robust to a sloped road and to camera pitch).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..classes import FV_TO_BEV, IGNORE_ID, bev_id

__all__ = ["pixel_rays", "lift_labels", "ground_filter_mask", "FLAT_BEV_IDS"]

FLAT_BEV_IDS: tuple[int, ...] = (bev_id("road"), bev_id("sidewalk"), bev_id("terrain"))


@lru_cache(maxsize=8)
def _rays_cached(K_bytes: bytes, h: int, w: int, stride: int) -> np.ndarray:
    K = np.frombuffer(K_bytes, dtype=np.float64).reshape(3, 3)
    Kinv = np.linalg.inv(K)
    v, u = np.mgrid[0:h:stride, 0:w:stride]
    uv1 = np.stack([u, v, np.ones_like(u)], axis=-1).astype(np.float64)
    rays = (uv1 @ Kinv.T).astype(np.float32)  # z component is exactly 1 for a pinhole K
    rays.setflags(write=False)
    return rays


def pixel_rays(K: np.ndarray, image_hw: tuple[int, int], stride: int = 1) -> np.ndarray:
    """Rays ``K^-1 [u, v, 1]`` of every ``stride``-th pixel: ``(ceil(H/s), ceil(W/s), 3)`` float32, z = 1."""
    K = np.ascontiguousarray(K, dtype=np.float64)
    return _rays_cached(K.tobytes(), int(image_hw[0]), int(image_hw[1]), int(stride))


def lift_labels(
    fv_labels: np.ndarray,
    depth_m: np.ndarray,
    K: np.ndarray,
    *,
    min_depth_m: float = 0.1,
    max_depth_m: float = 40.0,
    pixel_stride: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project the labelled pixels of one frame.

    Args:
        fv_labels: (H, W) uint8 FV ids (255 = unlabelled).
        depth_m: (H, W) z-depth in metres (0 or non-finite = no depth).
        K: (3, 3) intrinsics of that image.
        min_depth_m, max_depth_m: keep ``min < d <= max``.
        pixel_stride: lift every n-th pixel in u and v.
    Returns:
        ``(points_cam (N, 3) float32 metres in this camera's optical frame, bev_ids (N,) uint8)``.
    """
    fv = np.asarray(fv_labels)
    d = np.asarray(depth_m)
    if fv.shape != d.shape or fv.ndim != 2:
        raise ValueError(f"lift_labels: fv_labels {fv.shape} and depth_m {d.shape} must be the same (H, W)")
    s = int(pixel_stride)
    if s > 1:
        fv = fv[::s, ::s]
        d = d[::s, ::s]
    bev = FV_TO_BEV[fv.astype(np.uint8, copy=False)]
    with np.errstate(invalid="ignore"):
        valid = (bev != IGNORE_ID) & (d > min_depth_m) & (d <= max_depth_m)
    rays = pixel_rays(K, np.shape(fv_labels), s)
    dv = d[valid].astype(np.float32, copy=False)
    pts = rays[valid] * dv[:, None]
    return pts, bev[valid]


def ground_filter_mask(
    points: np.ndarray,
    bev_ids: np.ndarray,
    *,
    tolerance_m: float = 0.5,
    tile_m: float = 2.0,
    bin_m: float = 0.1,
    flat_ids: tuple[int, ...] = FLAT_BEV_IDS,
    max_bins: int = 512,
) -> np.ndarray:
    """Keep mask (N,) bool: flat-class points within ``tolerance_m`` of their tile's ground height.

    The ground height of a ``tile_m`` x ``tile_m`` tile (camera x, z) is the mode of the flat points'
    y (down) values in bins of ``bin_m``. Non-flat classes are always kept.

    Args:
        points: (N, 3) camera-frame points (x right, y down, z forward), metres.
        bev_ids: (N,) BEV ids.
    """
    keep = np.ones(len(points), dtype=bool)
    flat = np.isin(bev_ids, np.asarray(flat_ids, dtype=bev_ids.dtype))
    if not flat.any():
        return keep
    p = points[flat]
    tx = np.floor(p[:, 0] / tile_m).astype(np.int64)
    tz = np.floor(p[:, 2] / tile_m).astype(np.int64)
    tx -= tx.min()
    tz -= tz.min()
    ntz = int(tz.max()) + 1
    tile = tx * ntz + tz
    ntiles = int(tile.max()) + 1
    y0 = float(p[:, 1].min())
    yb = np.floor((p[:, 1] - y0) / bin_m).astype(np.int64)
    nb = min(int(yb.max()) + 1, max_bins)
    np.clip(yb, 0, nb - 1, out=yb)
    hist = np.bincount(tile * nb + yb, minlength=ntiles * nb).reshape(ntiles, nb)
    ground_y = y0 + (hist.argmax(axis=1) + 0.5) * bin_m  # (ntiles,)
    keep[flat] = np.abs(p[:, 1] - ground_y[tile]) <= tolerance_m + 0.5 * bin_m
    return keep
