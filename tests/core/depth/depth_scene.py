"""A tiny analytic world for the depth tests: a corridor (ground, two walls, an end wall) with
textures anchored in world coordinates, rendered exactly by ray-plane intersection.

World axes = camera optical axes at the start (x right, y down, z forward); the camera moves
along +z. Returns RGB and exact z-depth for any pose.
"""

from __future__ import annotations

import numpy as np

from skyeye_core.data import ArrayFrame, write_extract
from skyeye_core.geometry import make_K, make_T, rpy_to_R

# planes n . p = c (world frame), with the two in-plane axes used for the texture
PLANES = [
    (np.array([0.0, 1.0, 0.0]), 1.5, (0, 2)),    # ground, 1.5 m below the camera
    (np.array([1.0, 0.0, 0.0]), -4.0, (2, 1)),   # left wall
    (np.array([1.0, 0.0, 0.0]), 4.0, (2, 1)),    # right wall
    (np.array([0.0, 0.0, 1.0]), 60.0, (0, 1)),   # end wall
]


def texture(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """RGB in [0, 1] of in-plane coordinates (metres): checker + sines, different per channel."""
    checker = ((np.floor(a / 2.0) + np.floor(b / 2.0)) % 2)[..., None]
    s = np.stack([np.sin(1.3 * a + 0.5 * b), np.sin(0.9 * b - 0.3 * a + 1.0), np.sin(0.7 * a + 1.1 * b)], -1)
    return np.clip(0.25 + 0.35 * checker + 0.2 * s, 0, 1)


def render(K: np.ndarray, T_odom_cam: np.ndarray, wh: tuple[int, int], ss: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """``(rgb (H, W, 3) uint8, depth_m (H, W) float32 z-depth)``; colour supersampled ``ss x ss``
    per pixel (band-limited, so warps of two renders agree), depth at the pixel centre."""
    w, h = wh
    _, depth = _cast(K, T_odom_cam, np.mgrid[0:h, 0:w].astype(np.float64))
    off = (np.arange(ss) + 0.5) / ss - 0.5
    acc = np.zeros((h, w, 3))
    for dy in off:
        for dx in off:
            vu = np.mgrid[0:h, 0:w].astype(np.float64)
            vu[0] += dy
            vu[1] += dx
            acc += _cast(K, T_odom_cam, vu)[0]
    return (acc / ss ** 2 * 255).round().astype(np.uint8), depth


def _cast(K: np.ndarray, T_odom_cam: np.ndarray, vu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v, u = vu
    h, w = u.shape
    d_c = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T  # z = 1
    R, o = T_odom_cam[:3, :3], T_odom_cam[:3, 3]
    d_w = d_c @ R.T
    best = np.full((h, w), np.inf)
    rgb = np.zeros((h, w, 3))
    for n, c, (ia, ib) in PLANES:
        denom = d_w @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (c - n @ o) / denom
        ok = np.isfinite(t) & (t > 1e-6) & (t < best)
        p = o + d_w * t[..., None]
        col = texture(p[..., ia], p[..., ib])
        rgb[ok] = col[ok]
        best[ok] = t[ok]
    return rgb, best.astype(np.float32)  # d_c.z = 1, so t is z-depth


def pose(k: int, step_m: float = 0.8, yaw_deg: float = 0.5) -> np.ndarray:
    """Camera pose of frame k: forward ``step_m`` per frame, slight yaw (about the down axis)."""
    return make_T(rpy_to_R(0.0, np.deg2rad(yaw_deg * k), 0.0), [0.0, 0.0, step_m * k])


def K_for(wh: tuple[int, int]) -> np.ndarray:
    w, h = wh
    return make_K(0.9 * w, 0.9 * w, (w - 1) / 2, (h - 1) / 2)


def write_corridor_extract(out, n: int = 12, wh: tuple[int, int] = (64, 32)):
    """An extract of n frames driving down the corridor (depth_gt included)."""
    K = K_for(wh)
    frames = []
    for k in range(n):
        T = pose(k)
        rgb, depth = render(K, T, wh)
        frames.append(ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=T, rgb=rgb, depth_m=depth))
    return write_extract(out, K, np.eye(4), frames)
