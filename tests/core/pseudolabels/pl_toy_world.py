"""A tiny analytic street for pseudolabel tests (no dependency on skyeye_core.sim).

Odometry frame: x along the street, y left, z up; ground z = 0. Road |y| < 4 m, sidewalks 4..7 m, building
facades at |y| = 7 m (8 m tall, footprints to |y| = 15 m), one parked car box on the right. The camera rides
1.55 m above base_link looking along +x and moves ``step_m`` per frame. Rendering is exact ray casting, so GT depth
and GT labels agree with the BEV ground truth.
"""

from __future__ import annotations

import numpy as np

from skyeye_core.classes import bev_id, fv_id
from skyeye_core.data import ExtractWriter, FrameRecord, WindowConfig, build_windows
from skyeye_core.geometry import LITE_GRID, R_BASE_CAM_OPTICAL, make_K, make_T

CAM_H = 1.55
IMAGE_WH = (192, 64)
K = make_K(78.0, 78.0, 95.5, 31.5)
T_BASE_CAM = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, CAM_H])
CAR_X = (20.0, 24.4)
CAR_Y = (-3.6, -1.8)
CAR_H = 1.5


def T_odom_cam(k: int, step_m: float = 1.0) -> np.ndarray:
    return make_T(np.eye(3), [k * step_m, 0.0, 0.0]) @ T_BASE_CAM


def _ground_class(y: np.ndarray) -> np.ndarray:
    a = np.abs(y)
    return np.where(a < 4.0, 0, np.where(a < 7.0, 1, 2))  # 0 road, 1 sidewalk, 2 behind the facade


def render(T_oc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FV labels (H, W) uint8 and z-depth (H, W) float32 of a camera at pose ``T_oc``."""
    w, h = IMAGE_WH
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    d = rays_c @ T_oc[:3, :3].T  # odom direction per unit camera z
    o = T_oc[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_g = np.where(d[..., 2] < -1e-9, -o[2] / d[..., 2], np.inf)
        t_walls = []
        for ys in (7.0, -7.0):
            t = (ys - o[1]) / d[..., 1]
            zt = o[2] + t * d[..., 2]
            t_walls.append(np.where((t > 0) & (zt >= 0) & (zt <= 8.0), t, np.inf))
        lo = np.array([CAR_X[0], CAR_Y[0], 0.0])
        hi = np.array([CAR_X[1], CAR_Y[1], CAR_H])
        t1 = (lo - o) / d
        t2 = (hi - o) / d
        tn = np.nanmax(np.minimum(t1, t2), axis=-1)
        tf = np.nanmin(np.maximum(t1, t2), axis=-1)
        t_car = np.where((tf >= tn) & (tn > 0), tn, np.inf)
    t_wall = np.minimum(*t_walls)
    t = np.minimum(np.minimum(t_g, t_wall), t_car)
    lab = np.full((h, w), fv_id("sky"), np.uint8)
    hit_g = np.isfinite(t) & (t == t_g)
    yg = o[1] + t_g * d[..., 1]
    gc = _ground_class(yg)
    lab[hit_g & (gc == 0)] = fv_id("road")
    lab[hit_g & (gc == 1)] = fv_id("sidewalk")
    lab[np.isfinite(t) & (t == t_wall) & ~hit_g] = fv_id("building")
    lab[np.isfinite(t) & (t == t_car)] = fv_id("car")
    depth = np.where(np.isfinite(t), t, 0.0).astype(np.float32)  # rays have camera z = 1: t is z-depth
    return lab, depth


def bev_gt(T_oc: np.ndarray, grid=LITE_GRID) -> np.ndarray:
    """(Z, X) uint8 tensor-view BEV ground truth of a camera at ``T_oc`` (grid = camera frame)."""
    x, z = grid.bev_centres_m()
    X, Z = np.meshgrid(x, z)
    p = np.stack([X, np.full_like(X, CAM_H), Z], -1) @ T_oc[:3, :3].T + T_oc[:3, 3]
    a = np.abs(p[..., 1])
    out = np.full(X.shape, 255, np.uint8)
    out[a < 15.0] = bev_id("building")
    out[a < 7.0] = bev_id("sidewalk")
    out[a < 4.0] = bev_id("road")
    car = (p[..., 0] >= CAR_X[0]) & (p[..., 0] <= CAR_X[1]) & (p[..., 1] >= CAR_Y[0]) & (p[..., 1] <= CAR_Y[1])
    out[car] = bev_id("car")
    return out


def write_toy_extract(out, num_frames: int = 12, step_m: float = 1.0, grid=LITE_GRID, depth_gt: bool = True,
                      labelled: bool = True, unlabelled_every: int = 0, window: WindowConfig | None = None):
    """Write an extract directory of the toy street; returns its path."""
    wr = ExtractWriter(out, {"toy": num_frames, "step": step_m})
    frames = []
    for k in range(num_frames):
        T = T_odom_cam(k, step_m)
        lab, depth = render(T)
        is_lab = labelled and not (unlabelled_every and k % unlabelled_every == unlabelled_every - 1)
        wr.write_rgb(k, np.repeat(lab[..., None] * 20, 3, axis=2).astype(np.uint8))
        has = {"rgb": True, "fv_semantic": is_lab, "depth_gt": depth_gt, "bev_gt": True}
        if is_lab:
            wr.write_fv_semantic(k, lab)
        if depth_gt:
            wr.write_depth_gt(k, depth)
        wr.write_bev_gt(k, bev_gt(T, grid))
        frames.append(FrameRecord(k, 1_000_000_000 + k * 100_000_000, 0, T, is_lab, has))
    wcfg = window or WindowConfig()
    windows = build_windows(np.zeros(num_frames, int), np.array([f.labelled for f in frames]), wcfg)
    manifest = {"schema_version": 1, "K": K.reshape(-1).tolist(), "image_wh": list(IMAGE_WH), "grid": grid.to_dict(),
                "T_base_cam": T_BASE_CAM.reshape(-1).tolist()}
    return wr.finish(manifest, frames, windows, wcfg)
