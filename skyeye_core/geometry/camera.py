"""Pinhole camera model in the optical frame (x right, y down, z forward).

Intrinsics are a 3x3 matrix ``K`` in pixels: ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
Pixel coordinates put the centre of pixel (0, 0) at (0.0, 0.0) (OpenCV convention), so
resizing an image by factors (sx, sy) maps a coordinate u to ``(u + 0.5) * sx - 0.5``;
:func:`scale_intrinsics` applies exactly that to cx, cy (see docs/conventions.md).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "make_K",
    "scale_intrinsics",
    "resize_intrinsics",
    "project",
    "unproject",
    "unproject_depth_map",
    "check_K",
]


def make_K(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """3x3 intrinsics matrix (float64) from focal lengths and principal point in pixels."""
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def check_K(K: np.ndarray, what: str = "intrinsics") -> np.ndarray:
    """Validate a 3x3 intrinsics matrix; raise ValueError naming ``what`` otherwise."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"{what}: expected a 3x3 matrix, got shape {K.shape}")
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"{what}: fx and fy must be finite and > 0 (K[0]={K[0, 0]}, K[4]={K[1, 1]}); uncalibrated camera?")
    return K


def scale_intrinsics(K: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """Intrinsics for an image resized by factors ``sx`` (width) and ``sy`` (height).

    Pixel-centre aware: ``fx' = fx*sx``, ``cx' = (cx + 0.5)*sx - 0.5`` (same for y).
    """
    K = np.asarray(K, dtype=np.float64)
    out = K.copy()
    out[0, 0] = K[0, 0] * sx
    out[0, 1] = K[0, 1] * sx
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 1] = K[1, 1] * sy
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out


def resize_intrinsics(K: np.ndarray, from_wh: tuple[int, int], to_wh: tuple[int, int]) -> np.ndarray:
    """Intrinsics of an image resized from ``from_wh`` (W, H) to ``to_wh`` (W, H) pixels."""
    return scale_intrinsics(K, to_wh[0] / from_wh[0], to_wh[1] / from_wh[1])


def project(K: np.ndarray, p_cam: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Project camera-frame points ``p_cam`` (N, 3) metres to pixels.

    Returns ``(uv (N, 2) float64, z_m (N,))``; points with ``z <= eps`` get ``uv = nan``.
    """
    p = np.asarray(p_cam, dtype=np.float64).reshape(-1, 3)
    z = p[:, 2]
    valid = z > eps
    uv = np.full((p.shape[0], 2), np.nan)
    zs = np.where(valid, z, 1.0)
    uvw = p @ np.asarray(K, dtype=np.float64).T
    uv[valid, 0] = uvw[valid, 0] / zs[valid]
    uv[valid, 1] = uvw[valid, 1] / zs[valid]
    return uv, z


def unproject(K: np.ndarray, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
    """Back-project pixels ``uv`` (N, 2) with z-depth ``depth_m`` (N,) to camera points (N, 3)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    d = np.asarray(depth_m, dtype=np.float64).reshape(-1)
    Kinv = np.linalg.inv(np.asarray(K, dtype=np.float64))
    rays = np.concatenate([uv, np.ones((uv.shape[0], 1))], axis=1) @ Kinv.T
    return rays * d[:, None]


def unproject_depth_map(K: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
    """Back-project a z-depth map ``depth_m`` (H, W) to camera points (H, W, 3) metres."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    return unproject(K, uv, depth_m.ravel()).reshape(h, w, 3)
