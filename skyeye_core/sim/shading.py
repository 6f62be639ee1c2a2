"""Surface appearance: albedo and normal of every hit pixel (deferred shading).

Inputs are flat arrays over the hit pixels of one material group: world hit points, object-
local coordinates, pixel footprints (metres, for texture filtering). Patterns are anchored to
the surface (world x/y for the ground, facade u/v for walls, object frame for vehicles), so a
surface point keeps its colour from frame to frame.
"""

from __future__ import annotations

import numpy as np

from .ground import FORECOURT, LAWN, MARK_BIT, MATERIAL_MASK, ROAD, SIDEWALK, VERGE
from .objects import Material
from .textures import NoiseTexture, fade_pattern

__all__ = ["ground_albedo", "object_albedo", "box_normal_local"]

_F32 = np.float32


def _mix(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    return a + (b - a) * w[:, None]


def _rgb(n: int, colour) -> np.ndarray:
    return np.broadcast_to(np.asarray(colour, _F32), (n, 3)).copy()


def _joints(u: np.ndarray, v: np.ndarray, pu: float, pv: float, width: float, fp: np.ndarray, stagger: bool = False) -> np.ndarray:
    """1 on paving joints of a ``pu x pv`` metre pattern (faded with footprint)."""
    row = np.floor(v / pv)
    uu = u + (0.5 * pu * (row % 2) if stagger else 0.0)
    ju = np.abs((uu / pu) % 1.0 - 0.5) > 0.5 - width / pu
    jv = np.abs((v / pv) % 1.0 - 0.5) > 0.5 - width / pv
    mean = min(1.0, 2 * width / pu + 2 * width / pv)
    return fade_pattern((ju | jv).astype(_F32), mean, fp, min(pu, pv))


def ground_albedo(raw: np.ndarray, x: np.ndarray, y: np.ndarray, fp: np.ndarray, curb: np.ndarray, tex: NoiseTexture) -> np.ndarray:
    """Albedo (N, 3) of ground hits: raster bytes ``raw`` (N,), world ``x, y`` (N,), footprints."""
    n = raw.shape[0]
    mat = raw & MATERIAL_MASK
    fine = tex.sample(x, y, fp)
    mid = tex.sample(x + 3.1, y - 7.7, fp, scale=8.0)
    coarse = tex.sample(x - 11.3, y + 5.9, fp, scale=60.0)
    out = np.empty((n, 3), _F32)
    m = mat == ROAD
    if np.any(m):
        g = 0.34 + 0.05 * fine[m] + 0.035 * mid[m] + 0.04 * coarse[m]
        out[m] = g[:, None] * np.array([1.0, 1.0, 1.04], _F32)
        mk = m & ((raw & MARK_BIT) > 0)
        if np.any(mk):
            w = np.clip(0.9 - 0.25 * np.abs(mid[mk]), 0.5, 1.0)
            out[mk] = _mix(out[mk], _rgb(int(mk.sum()), (0.88, 0.88, 0.84)), w)
    for matid, base, pu, pv, stag in ((SIDEWALK, (0.6, 0.58, 0.55), 0.3, 0.3, False), (FORECOURT, (0.62, 0.42, 0.36), 0.24, 0.12, True)):
        m = mat == matid
        if np.any(m):
            j = _joints(x[m], y[m], pu, pv, 0.012, fp[m], stag)
            g = 1.0 + 0.12 * fine[m] + 0.06 * mid[m] + 0.05 * coarse[m] - 0.35 * j
            out[m] = np.asarray(base, _F32)[None] * g[:, None]
    m = (mat == LAWN) | (mat == VERGE)
    if np.any(m):
        g = 1.0 + 0.25 * fine[m] + 0.12 * mid[m]
        dry = np.clip(0.5 + 1.2 * coarse[m], 0.0, 1.0)
        col = _mix(_rgb(int(m.sum()), (0.23, 0.38, 0.13)), _rgb(int(m.sum()), (0.4, 0.42, 0.2)), dry)
        out[m] = col * g[:, None]
    m = ~np.isin(mat, (ROAD, SIDEWALK, FORECOURT, LAWN, VERGE))
    if np.any(m):  # gravel / footprint seen through numerical gaps
        out[m] = np.array([0.45, 0.42, 0.36], _F32) * (1 + 0.2 * fine[m])[:, None]
    if np.any(curb):
        out[curb] = np.array([0.68, 0.67, 0.64], _F32) * (1 + 0.1 * fine[curb])[:, None]
    return out


def box_normal_local(face: np.ndarray) -> np.ndarray:
    """Local normals (N, 3) of box faces 0..5 = -x, +x, -y, +y, -z, +z."""
    n = np.zeros((face.shape[0], 3), _F32)
    axis = face // 2
    n[np.arange(face.shape[0]), axis] = np.where(face % 2 == 1, 1.0, -1.0)
    return n


def _face_uv(lx, ly, lz, face, half):
    """Wall coordinates: u along the wall from its left edge, v = height above the box bottom."""
    along_x = face >= 2  # walls facing +-y run along x
    u = np.where(along_x, lx + half[:, 0], ly + half[:, 1])
    span = np.where(along_x, 2 * half[:, 0], 2 * half[:, 1])
    v = lz + half[:, 2]
    return u, v, span


def _hash01(*keys: np.ndarray) -> np.ndarray:
    """Deterministic pseudo-random float32 in [0, 1) from integer keys (uint32 arithmetic)."""
    h = np.full(keys[0].shape, 2166136261, np.uint32)
    for k, mult in zip(keys, (73856093, 19349663, 83492791)):
        h ^= k.astype(np.uint32) * np.uint32(mult)
    h *= np.uint32(2654435761)
    return (h >> np.uint32(8)).astype(_F32) * _F32(1.0 / (1 << 24))


def _facade(lx, ly, u, v, span, top, half, colour, param, fp, tex, oid, sh) -> np.ndarray:
    """Plaster walls with framed windows (per-window glass tone, some curtains), shop fronts, cornice, roof."""
    height = (2 * half[:, 2]).astype(_F32)
    spacing, floor_h = param[:, 0], param[:, 1]
    sp = span / np.maximum(np.round(span / spacing), 1.0)
    qu, qv = u / sp, v / floor_h
    iu, iv = np.floor(qu), np.floor(qv)
    du, fv = np.abs(qu - iu - 0.5), qv - iv
    b = _hash01(oid)  # per building
    half_w = 0.17 + 0.12 * b  # window width varies per building
    rnd = _hash01(oid, iu.astype(np.int32), iv.astype(np.int32))  # per window
    rows_ok = (v > 0.6) & (v < height - 0.7)
    win = (du < half_w) & (fv > 0.28) & (fv < 0.8) & rows_ok
    shop = (b < 0.15) & (v < floor_h)
    win |= shop & (du < 0.42) & (v > 0.35) & (v < floor_h - 0.35)
    frame = (du < half_w + 0.04) & (fv > 0.24) & (fv < 0.84) & ~win & rows_ok
    g = 1.0 + 0.08 * tex.sample(u + sh, v, fp, scale=2.0) + 0.05 * tex.sample(u * 0.5 - sh, v * 0.5, fp, scale=12.0)
    g[v > height - 0.45] *= 0.8  # cornice
    wall = colour * g[:, None]
    level = 0.1 + 0.25 * rnd + 0.12 * np.clip((fv - 0.28) * (1 / 0.52), 0.0, 1.0) + 0.06 * tex.sample(u * 0.2 + sh, v * 0.2, fp, scale=30.0)
    glass = level[:, None] * np.array([0.85, 0.95, 1.12], _F32)
    curtain = (rnd > 0.7) & (fv < 0.5)
    glass[curtain] = np.array([0.62, 0.58, 0.5], _F32) * (0.8 + 0.4 * rnd[curtain])[:, None]
    out = wall.copy()
    out[frame] = np.minimum(wall[frame] * 1.25, 0.95)
    out[win] = glass[win]
    w = np.clip(1.5 - fp / 0.6, 0.0, 1.0)[:, None]  # far facades: blend windows into a mean tone
    out = (0.65 * wall + 0.35 * glass) * (1 - w) + out * w
    if np.any(top):
        out[top] = np.array([0.3, 0.28, 0.27], _F32) * (1 + 0.15 * tex.sample(lx[top] + sh[top], ly[top], fp[top]))[:, None]
    return out.astype(_F32, copy=False)


def object_albedo(material: int, lx: np.ndarray, ly: np.ndarray, lz: np.ndarray, face: np.ndarray, half: np.ndarray,
                  colour: np.ndarray, param: np.ndarray, fp: np.ndarray, tex: NoiseTexture,
                  oid: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) of one material's hits in object-local coordinates (metres)."""
    n = lx.shape[0]
    sh = (oid % 97).astype(_F32) * 3.7  # per-object texture offset
    half = half.astype(_F32)
    param = param.astype(_F32, copy=False)
    u, v, span = _face_uv(lx, ly, lz, face, half)
    top = face == 5
    if material == Material.FACADE:
        return _facade(lx, ly, u, v, span, top, half, colour, param, fp, tex, oid, sh)
    nz = tex.sample(u + sh, v - sh, fp, scale=0.5)
    if material == Material.PAINT:  # car body: tyres on the sides, lights front and rear
        L = 2 * half[:, 0]
        out = colour * (1.0 + 0.03 * nz)[:, None]
        side = (face == 2) | (face == 3)
        wheel = np.zeros(n, bool)
        for wx in (-0.5, 0.5):
            wheel |= np.hypot(lx - wx * (L - 1.6), v - 0.33) < 0.34
        out = np.where((side & wheel)[:, None], np.array([0.05, 0.05, 0.05], _F32), out)
        bumper = (v < 0.3) & ~top
        out = np.where((bumper & ~(side & wheel))[:, None], out * 0.45, out)
        lamp = (v > 0.5) & (v < 0.68) & (np.abs(ly) > half[:, 1] - 0.45) & (np.abs(ly) < half[:, 1] - 0.08)
        out = np.where((lamp & (face == 1))[:, None], np.array([0.95, 0.93, 0.85], _F32), out)
        out = np.where((lamp & (face == 0))[:, None], np.array([0.7, 0.05, 0.05], _F32), out)
        return out.astype(_F32)
    if material in (Material.CABIN, Material.TRUCK_CAB):
        out = colour * (1.0 + 0.03 * nz)[:, None]
        if material == Material.CABIN:
            glass = ~top & (np.minimum(u, span - u) > 0.12) & (v > 0.05) & (v < 2 * half[:, 2] - 0.08)
        else:
            glass = ~top & (v > 1.75) & (v < 2 * half[:, 2] - 0.2) & (np.minimum(u, span - u) > 0.15) & (face != 0)
        g = (0.1 + 0.05 * tex.sample(u + sh, v, fp, scale=10.0))[:, None] * np.array([0.9, 1.0, 1.1], _F32)
        return np.where(glass[:, None], g, out).astype(_F32)
    if material == Material.CARGO:
        ribs = fade_pattern(((u % 0.6) < 0.05).astype(_F32), 0.08, fp, 0.1)
        return (colour * (1.0 + 0.04 * nz - 0.12 * ribs)[:, None]).astype(_F32)
    if material == Material.CHASSIS:
        out = colour * (1.0 + 0.1 * nz)[:, None]
        wheel = np.zeros(n, bool)
        for wx in (0.15, 0.3, 0.8):
            wheel |= np.hypot(u - wx * span, v - 0.5) < 0.5
        return np.where(wheel[:, None], np.array([0.04, 0.04, 0.04], _F32), out).astype(_F32)
    if material in (Material.CLOTH, Material.SKIN, Material.BIKE, Material.POLE):
        return (colour * (1.0 + 0.08 * nz)[:, None]).astype(_F32)
    if material == Material.TRUNK:
        return (colour * (1.0 + 0.2 * tex.sample(np.arctan2(ly, lx) * 0.3 + sh, lz * 0.15, fp))[:, None]).astype(_F32)
    if material in (Material.FOLIAGE, Material.HEDGE):
        a = tex.sample(lx * 0.7 + lz * 0.5 + sh, ly * 0.7 - lz * 0.4, fp, scale=1.5)
        b = tex.sample(lx * 0.3 - sh, ly * 0.3 + lz * 0.3, fp, scale=6.0)
        g = np.clip(1.0 + 0.35 * a + 0.2 * b, 0.45, 1.6)
        return (colour * g[:, None]).astype(_F32)
    return _rgb(n, (0.5, 0.5, 0.5))
