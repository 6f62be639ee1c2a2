"""``render_frame``: RGB, FV labels, z-depth and BEV ground truth of one camera pose.

Pipeline: cull primitives (distance + frustum), ray-cast the ground and the primitives,
shade (albedo x (sky ambient + sun Lambert)), add sky and haze, apply the frame's exposure
and sensor noise (seeded by the world seed and the time), and build the BEV ground truth.

Depth convention: ``depth_m`` is z-depth (along the optical axis) in metres; 0 where nothing
was hit (sky) and beyond ``render.max_depth_m`` (those far pixels are labelled 255).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..classes import FV_SKY, IGNORE_ID
from ..errors import InputError
from ..geometry import PAPER_GRID, GridSpec, check_K
from .bev_gt import bev_ground_truth
from .ground import MATERIAL_FV
from .objects import BOX, CYLINDER, Footprints, Prims
from .raycast import PRIM_GROUND, PRIM_NONE, Camera, cast_ground, cast_prims
from .shading import box_normal_local, ground_albedo, object_albedo
from .world import World

__all__ = ["RenderedFrame", "render_frame", "cull_prims", "frame_prims"]


@dataclass
class RenderedFrame:
    """One rendered frame.

    rgb (H, W, 3) uint8; fv_labels (H, W) uint8 (FV ids, 255 unlabelled); depth_m (H, W)
    float32 z-depth (0 = none); bev_gt (Z, X) uint8 tensor view (255 unknown).
    """

    rgb: np.ndarray
    fv_labels: np.ndarray
    depth_m: np.ndarray
    bev_gt: np.ndarray


def cull_prims(prims: Prims, cam: Camera, range_m: float) -> np.ndarray:
    """Indices of primitives whose bounding sphere meets the view frustum within ``range_m``."""
    if len(prims) == 0:
        return np.zeros(0, np.int64)
    p = (prims.center - cam.c_w) @ cam.R_wc  # camera frame
    r = prims.bound_radius()
    keep = (np.linalg.norm(p, axis=1) - r < range_m) & (p[:, 2] > -r)
    mx, my = 1.0 / cam.K[0, 0], 1.0 / cam.K[1, 1]  # half a pixel of slack
    for comp, lo, hi in ((0, cam.xu[0] - mx, cam.xu[-1] + mx), (1, cam.yv[0] - my, cam.yv[-1] + my)):
        keep &= (p[:, comp] - hi * p[:, 2]) / np.sqrt(1.0 + hi * hi) < r  # right / bottom planes
        keep &= (lo * p[:, 2] - p[:, comp]) / np.sqrt(1.0 + lo * lo) < r  # left / top planes
    return np.flatnonzero(keep)


def frame_prims(world: World, cam: Camera, t_s: float) -> tuple[Prims, Footprints]:
    """Static and moving primitives visible to ``cam`` at time ``t_s``, and every footprint then."""
    rng_m = world.config.render.cull_range_m
    dyn, dyn_fp = world.dynamic_at(t_s, cam.c_w[:2], rng_m + 15.0)
    prims = Prims.concat([world.static.take(cull_prims(world.static, cam, rng_m)), dyn.take(cull_prims(dyn, cam, rng_m))])
    return prims, Footprints.concat([world.static_footprints, dyn_fp])


def _validate(T_odom_cam: np.ndarray, K: np.ndarray, image_wh) -> tuple[np.ndarray, np.ndarray, int, int]:
    T = np.asarray(T_odom_cam, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"T_odom_cam: expected a finite 4x4 transform, got shape {T.shape}")
    try:
        K = check_K(K, "K")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    w, h = (int(v) for v in image_wh)
    if w <= 0 or h <= 0:
        raise InputError(f"image_wh: expected positive (W, H), got {tuple(image_wh)}")
    return T, K, w, h


def _normals(prims: Prims, idx: np.ndarray, face: np.ndarray, lx, ly, lz) -> np.ndarray:
    """World normals (N, 3) of primitive hits from the local hit point / face."""
    kind = prims.kind[idx]
    n = box_normal_local(face)
    cyl = kind == CYLINDER
    side = cyl & (face == 0)
    if np.any(side):
        rr = np.maximum(np.hypot(lx[side], ly[side]), 1e-9)
        n[side] = np.stack([lx[side] / rr, ly[side] / rr, np.zeros(int(side.sum()))], axis=1)
    ell = (kind != BOX) & ~cyl
    if np.any(ell):
        hh = prims.half[idx[ell]]
        g = np.stack([lx[ell] / hh[:, 0] ** 2, ly[ell] / hh[:, 1] ** 2, lz[ell] / hh[:, 2] ** 2], axis=1)
        n[ell] = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
    c, s = np.cos(prims.yaw[idx]), np.sin(prims.yaw[idx])
    return np.stack([c * n[:, 0] - s * n[:, 1], s * n[:, 0] + c * n[:, 1], n[:, 2]], axis=1).astype(np.float32)


def _sky(dx, dy, dz, tex) -> np.ndarray:
    norm = np.sqrt(dx * dx + dy * dy + dz * dz)
    el = np.clip(dz / norm, -0.2, 1.0)
    w = np.clip(el * 2.2, 0.0, 1.0)[:, None]
    col = np.array([0.8, 0.85, 0.9], np.float32) * (1 - w) + np.array([0.42, 0.6, 0.85], np.float32) * w
    ez = np.maximum(el, 0.03)
    cu, cv = dx / norm / ez * 600.0, dy / norm / ez * 600.0
    cloud = tex.sample(cu, cv, np.full(cu.shape, 4.0), scale=400.0) + 0.5 * tex.sample(cu * 3.1, cv * 3.1, np.full(cu.shape, 4.0), scale=400.0)
    amt = np.clip((cloud - 0.15) * 1.8, 0.0, 0.85)[:, None] * np.clip(el * 6, 0.2, 1.0)[:, None]
    return col * (1 - amt) + np.array([0.93, 0.93, 0.95], np.float32) * amt


@lru_cache(maxsize=8)
def _noise_bank(seed: int) -> np.ndarray:
    return np.random.default_rng([seed, 0x5EED]).standard_normal(1 << 23, dtype=np.float32)


def _noise(seed: int, key: int, n: int) -> np.ndarray:
    """Unit Gaussian sensor noise (n,): a seeded window into a fixed bank (cheap, deterministic)."""
    bank = _noise_bank(seed)
    if n > bank.size // 2:
        return np.random.default_rng([seed, key & 0x7FFFFFFF, 0x5EED]).standard_normal(n, dtype=np.float32)
    off = int(np.random.default_rng([seed, key & 0x7FFFFFFF]).integers(0, bank.size - n))
    return bank[off:off + n]


_RAY_NORMS: dict = {}


def _inv_ray_norm(cam: Camera) -> np.ndarray:
    key = (cam.width, cam.height, tuple(cam.K.ravel().tolist()))
    if key not in _RAY_NORMS:
        if len(_RAY_NORMS) > 8:
            _RAY_NORMS.clear()
        xu, yv = cam.xu[None, :], cam.yv[:, None]
        _RAY_NORMS[key] = (1.0 / np.sqrt(xu * xu + yv * yv + 1.0)).astype(np.float32).ravel()
    return _RAY_NORMS[key]


def render_frame(world: World, T_odom_cam: np.ndarray, K: np.ndarray, image_wh: tuple[int, int], t_s: float,
                 grid: GridSpec = PAPER_GRID) -> RenderedFrame:
    """Render the world from camera pose ``T_odom_cam`` (optical frame) at time ``t_s`` seconds."""
    T, K, W, H = _validate(T_odom_cam, K, image_wh)
    rcfg = world.config.render
    cam = Camera(T[:3, :3], T[:3, 3], K, W, H)
    buf = cast_ground(cam, world.ground)
    prims, footprints = frame_prims(world, cam, t_s)
    cast_prims(cam, prims, buf, rcfg.near_m)
    dx, dy, dz = (a.ravel() for a in cam.dirs(cam.R_wc, f32=True))
    t = buf.t.ravel()
    pid = buf.prim.ravel()
    face = buf.face.ravel()
    far = (pid != PRIM_NONE) & (t > rcfg.max_depth_m)
    pid = np.where(far, PRIM_NONE, pid)
    n_px = W * H
    albedo = np.zeros((n_px, 3), np.float32)
    normal = np.zeros((n_px, 3), np.float32)
    labels = np.full(n_px, FV_SKY, np.uint8)
    inv_norm = _inv_ray_norm(cam)  # 1 / |d| per pixel (rotation-invariant)
    dist = t / inv_norm
    fpx = dist * np.float32(1.0 / K[0, 0])
    g = np.flatnonzero(pid == PRIM_GROUND)
    if g.size:
        raw = buf.ground_raw.ravel()[g]
        curb = face[g] == 1
        hx, hy = buf.hit_xy.reshape(-1, 2)[g, 0], buf.hit_xy.reshape(-1, 2)[g, 1]
        cosi = np.abs(dz[g]) * inv_norm[g]
        albedo[g] = ground_albedo(raw, hx, hy, fpx[g] / np.maximum(cosi, 0.05), curb, world.texture)
        normal[g] = (0.0, 0.0, 1.0)
        if np.any(curb):
            hn = np.hypot(dx[g][curb], dy[g][curb])
            normal[g[curb]] = np.stack([-dx[g][curb] / hn, -dy[g][curb] / hn, np.zeros(int(curb.sum()))], axis=1)
        labels[g] = MATERIAL_FV[raw]
    o = np.flatnonzero(pid >= 0)
    if o.size:
        idx = pid[o]
        rel = (T[:3, 3] - prims.center[idx]).astype(np.float32)  # camera relative to the primitive centre
        px = rel[:, 0] + t[o] * dx[o]
        py = rel[:, 1] + t[o] * dy[o]
        lz = rel[:, 2] + t[o] * dz[o]
        c, s = np.cos(prims.yaw[idx]).astype(np.float32), np.sin(prims.yaw[idx]).astype(np.float32)
        lx, ly = c * px + s * py, -s * px + c * py
        nrm = _normals(prims, idx, face[o], lx, ly, lz)
        normal[o] = nrm
        cosi = np.abs(nrm[:, 0] * dx[o] + nrm[:, 1] * dy[o] + nrm[:, 2] * dz[o]) * inv_norm[o]
        fp = fpx[o] / np.maximum(cosi, 0.1)
        mat = prims.material[idx]
        for m in np.unique(mat):
            sel = mat == m
            j = idx[sel]
            albedo[o[sel]] = object_albedo(int(m), lx[sel], ly[sel], lz[sel], face[o][sel], prims.half[j], prims.colour[j],
                                           prims.param[j], fp[sel], world.texture, prims.obj[j])
        labels[o] = prims.fv_class[idx]
    # Lighting: hemispherical sky ambient plus a Lambertian sun.
    az, el = np.deg2rad(rcfg.sun_azimuth_deg), np.deg2rad(rcfg.sun_elevation_deg)
    sun = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], np.float32)
    lit = np.clip(normal @ sun, 0.0, None)
    light = rcfg.ambient * (0.8 + 0.2 * normal[:, 2]) + (1.05 - rcfg.ambient) * lit
    colour = albedo * light[:, None] * np.array([1.0, 0.98, 0.94], np.float32)
    hit = pid != PRIM_NONE
    sky = ~hit
    if np.any(sky):
        colour[sky] = _sky(dx[sky], dy[sky], dz[sky], world.texture)
    haze = np.array([0.78, 0.82, 0.88], np.float32)
    hz = 1.0 - np.exp(np.where(hit, dist, np.float32(0.0)) * np.float32(-1.0 / rcfg.haze_distance_m))
    colour += (haze[None, :] - colour) * hz[:, None]
    labels[far] = IGNORE_ID
    # Exposure drift and sensor noise: deterministic in (seed, time).
    key = int(round(t_s * 1000.0))
    ph = (world.seed % 1000) * 0.37
    gain = 1.0 + rcfg.exposure_jitter * (0.7 * np.sin(2 * np.pi * t_s / 7.3 + ph) + 0.3 * np.sin(2 * np.pi * t_s / 2.9 + 2 * ph))
    img = colour.reshape(-1)
    img *= np.float32(255.0 * gain)
    if rcfg.noise_std > 0:
        img += _noise(world.seed, key, img.size) * np.float32(rcfg.noise_std)
    img += np.float32(0.5)
    rgb = np.clip(img, 0, 255, out=img).astype(np.uint8).reshape(H, W, 3)
    depth = np.where(hit, t, np.float32(0.0)).reshape(H, W)
    bev = bev_ground_truth(world.ground, footprints, T, grid, K, (W, H))
    return RenderedFrame(rgb, labels.reshape(H, W), depth, bev)
