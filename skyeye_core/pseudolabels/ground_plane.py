"""Optional lifting of flat classes onto a fitted ground plane (``flat_depth: ground_plane``; not in the paper).

Road, sidewalk and terrain lie on the ground by definition. Predicted depth is noisy (an error of 20 % at 20 m
moves a road point 4 m), while a plane fitted to thousands of such points is accurate. Per source frame, a plane
``y = a x + b z + c`` (camera frame, y down) is fitted robustly (least squares, re-fitted on the points within
2.5 robust sigmas) to the flat-class points within ``range_m``; each flat-class pixel then takes the depth where
its ray meets that plane. A fit whose camera height ``c`` or tilt is implausible is rejected (depth unchanged).
Other classes keep their depth. With exact depth this costs a little (curbs are 0.15 m above the road), with
predicted depth it is what makes the static classes usable (docs/pseudolabels.md, "Measured").
"""

from __future__ import annotations

import numpy as np

from ..classes import FV_TO_BEV
from .lift import FLAT_BEV_IDS, lift_labels, pixel_rays

__all__ = ["fit_ground_plane", "depth_on_ground_plane"]


def fit_ground_plane(points: np.ndarray, *, range_m: float = 20.0, iterations: int = 3,
                     height_range_m: tuple[float, float] = (0.3, 5.0), max_tilt_deg: float = 15.0) -> tuple[float, float, float] | None:
    """Robust plane ``y = a x + b z + c`` through camera-frame ground points (N, 3), or None.

    Returns None with fewer than 50 points in range, or when ``c`` (the camera height above the plane, metres)
    is outside ``height_range_m`` or the plane is tilted more than ``max_tilt_deg`` from the camera's x-z plane.
    """
    p = np.asarray(points, dtype=np.float64)
    p = p[(p[:, 2] > 0) & (np.hypot(p[:, 0], p[:, 2]) <= range_m)]
    if len(p) < 50:
        return None
    keep = np.ones(len(p), dtype=bool)
    coef = None
    for _ in range(max(1, iterations)):
        A = np.c_[p[keep, 0], p[keep, 2], np.ones(int(keep.sum()))]
        if len(A) < 50:
            return None
        coef, *_ = np.linalg.lstsq(A, p[keep, 1], rcond=None)
        r = p[:, 1] - (coef[0] * p[:, 0] + coef[1] * p[:, 2] + coef[2])
        sigma = 1.4826 * np.median(np.abs(r[keep])) + 1e-3
        keep = np.abs(r) <= 2.5 * sigma
    a, b, c = (float(v) for v in coef)
    tilt = np.degrees(np.arctan(np.hypot(a, b)))
    if not (height_range_m[0] <= c <= height_range_m[1]) or tilt > max_tilt_deg:
        return None
    return a, b, c


def depth_on_ground_plane(fv_labels: np.ndarray, depth_m: np.ndarray, K: np.ndarray, *, range_m: float = 20.0,
                          min_depth_m: float = 0.1, max_depth_m: float = 40.0, fit_stride: int = 2) -> np.ndarray:
    """Depth (H, W) float32 with every flat-class pixel moved onto the frame's fitted ground plane.

    The plane is fitted to the flat-class points of every ``fit_stride``-th pixel; pixels whose ray does not meet
    it in front of the camera keep their depth; with no plausible plane the depth is returned unchanged.
    """
    pts, ids = lift_labels(fv_labels, depth_m, K, min_depth_m=min_depth_m, max_depth_m=max_depth_m,
                           pixel_stride=fit_stride)
    flat = np.isin(ids, np.asarray(FLAT_BEV_IDS, dtype=ids.dtype))
    plane = fit_ground_plane(pts[flat], range_m=range_m)
    if plane is None:
        return np.asarray(depth_m, dtype=np.float32)
    a, b, c = plane
    rays = pixel_rays(K, np.shape(fv_labels))
    denom = rays[..., 1] - a * rays[..., 0] - b  # ray z = 1: t * ry = a * t * rx + b * t + c
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(denom > 1e-6, c / denom, 0.0)
    is_flat = np.isin(FV_TO_BEV[np.asarray(fv_labels, dtype=np.uint8)], np.asarray(FLAT_BEV_IDS, dtype=np.uint8))
    out = np.asarray(depth_m, dtype=np.float32).copy()
    sel = is_flat & (t > 0)
    out[sel] = t[sel]
    return out
