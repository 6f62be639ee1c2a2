"""Vectorised ray casting: ground planes with curbs, then primitives inside their screen rectangles.

Rays: pixel (u, v) has the optical-frame direction ``d = ((u - cx)/fx, (v - cy)/fy, 1)``, so
the ray parameter ``t`` of a hit *is* its z-depth. The direction is separable in u and v,
which lets every primitive build its ray block from two 1-D arrays without a gather.

Buffers (all (H, W)): ``t`` float32 z-depth (inf = no hit), ``prim`` int32 (-1 ground, -2
nothing, >= 0 primitive index), ``face`` int8 (box face 0..5 = -x, +x, -y, +y, -z, +z;
cylinder 0 side / 5 top; ellipsoid 0; ground 0 top / 1 curb face).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ground import MATERIAL_MASK, ROAD, GroundRaster
from .objects import BOX, CYLINDER, Material, Prims

__all__ = ["Camera", "Buffers", "cast_ground", "cast_prims", "screen_rects"]

PRIM_GROUND, PRIM_NONE = -1, -2


@dataclass
class Camera:
    """A pinhole camera pose in the world: ``R_wc`` (3, 3), centre ``c_w`` (3,), intrinsics."""

    R_wc: np.ndarray
    c_w: np.ndarray
    K: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        self.xu = ((np.arange(self.width) - cx) / fx).astype(np.float64)  # (W,)
        self.yv = ((np.arange(self.height) - cy) / fy).astype(np.float64)  # (H,)
        self._xu32, self._yv32 = self.xu.astype(np.float32), self.yv.astype(np.float32)

    def dirs(self, R: np.ndarray, rows: slice = slice(None), cols: slice = slice(None), f32: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Components (3 x (h, w)) of ``R @ d`` for the pixel block ``rows x cols`` (float32 if ``f32``)."""
        if f32:
            xu, yv = self._xu32[cols][None, :], self._yv32[rows][:, None]
            R = [[float(v) for v in row] for row in np.asarray(R)]
        else:
            xu, yv = self.xu[cols][None, :], self.yv[rows][:, None]
        return tuple(R[k][0] * xu + (R[k][1] * yv + R[k][2]) for k in range(3))


@dataclass
class Buffers:
    t: np.ndarray
    prim: np.ndarray
    face: np.ndarray
    ground_raw: np.ndarray  # raster byte of ground hits (H, W) uint8
    hit_xy: np.ndarray  # (H, W, 2) world x, y of ground hits (float64)


def cast_ground(cam: Camera, ground: GroundRaster) -> Buffers:
    """Hit the raised plane (z = curb height) where it is not road, else the road (z = 0); curb faces between."""
    H, W = cam.height, cam.width
    dx, dy, dz = cam.dirs(cam.R_wc)
    cx, cy, cz = cam.c_w
    h = ground.curb_height_m
    t = np.full((H, W), np.inf, np.float64)
    prim = np.full((H, W), PRIM_NONE, np.int32)
    face = np.zeros((H, W), np.int8)
    raw = np.zeros((H, W), np.uint8)
    hit_xy = np.zeros((H, W, 2))
    down = dz < -1e-9
    if not np.any(down):
        return Buffers(t.astype(np.float32), prim, face, raw, hit_xy)
    dxs, dys, dzs = dx[down], dy[down], dz[down]
    t_hi = (h - cz) / dzs
    t_lo = (0.0 - cz) / dzs
    x_hi, y_hi = cx + t_hi * dxs, cy + t_hi * dys
    m_hi = ground.lookup(x_hi, y_hi)
    raised = (m_hi & MATERIAL_MASK) != ROAD
    tt = np.where(raised, t_hi, t_lo)
    xx = np.where(raised, x_hi, cx + t_lo * dxs)
    yy = np.where(raised, y_hi, cy + t_lo * dys)
    mm = m_hi.copy()
    ff = np.zeros(tt.shape, np.int8)
    low = ~raised
    m_lo = ground.lookup(xx[low], yy[low])
    curb = (m_lo & MATERIAL_MASK) != ROAD
    idx_low = np.flatnonzero(low)
    mm[idx_low] = m_lo
    if np.any(curb):  # the ray crosses the curb face between the two planes: bisect for it
        ci = idx_low[curb]
        a, b = t_hi[ci].copy(), t_lo[ci].copy()
        mat_b = m_lo[curb]
        for _ in range(7):
            mid = 0.5 * (a + b)
            mmid = ground.lookup(cx + mid * dxs[ci], cy + mid * dys[ci])
            r = (mmid & MATERIAL_MASK) != ROAD
            b = np.where(r, mid, b)
            mat_b = np.where(r, mmid, mat_b)
            a = np.where(r, a, mid)
        tt[ci] = b
        xx[ci] = cx + b * dxs[ci]
        yy[ci] = cy + b * dys[ci]
        mm[ci] = mat_b & MATERIAL_MASK  # curb faces carry no markings
        ff[ci] = 1
    t[down], prim[down], face[down], raw[down] = tt, PRIM_GROUND, ff, mm
    hit_xy[down, 0], hit_xy[down, 1] = xx, yy
    return Buffers(t.astype(np.float32), prim, face, raw, hit_xy)


_EDGES = np.array([(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)])
_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)  # (8, 3)


def screen_rects(cam: Camera, prims: Prims, near_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel rectangles (N, 4) ``r0, r1, c0, c1`` (half-open) of primitives' boxes; valid (N,); nearest z (N,).

    Box edges that cross the near plane are clipped, so rectangles are exact bounds of the
    visible part of each primitive's bounding box.
    """
    n = len(prims)
    if n == 0:
        return np.zeros((0, 4), np.int64), np.zeros(0, bool), np.zeros(0)
    c, s = np.cos(prims.yaw), np.sin(prims.yaw)
    loc = _SIGNS[None] * prims.half[:, None, :]  # (N, 8, 3)
    wx = prims.center[:, None, 0] + c[:, None] * loc[..., 0] - s[:, None] * loc[..., 1]
    wy = prims.center[:, None, 1] + s[:, None] * loc[..., 0] + c[:, None] * loc[..., 1]
    wz = prims.center[:, None, 2] + loc[..., 2]
    pw = np.stack([wx, wy, wz], axis=-1) - cam.c_w  # (N, 8, 3)
    pc = pw @ cam.R_wc  # rows: R_wc^T p
    a, b = pc[:, _EDGES[:, 0]], pc[:, _EDGES[:, 1]]  # (N, 12, 3)
    za, zb = a[..., 2] - near_m, b[..., 2] - near_m
    cross = (za * zb) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(cross, za / (za - zb), 0.0)
    clip = a + f[..., None] * (b - a)
    pts = np.concatenate([pc, clip], axis=1)  # (N, 20, 3)
    ok = np.concatenate([pc[..., 2] >= near_m, cross], axis=1)
    z = np.where(ok, np.maximum(pts[..., 2], near_m), 1.0)
    u = cam.K[0, 0] * pts[..., 0] / z + cam.K[0, 2]
    v = cam.K[1, 1] * pts[..., 1] / z + cam.K[1, 2]
    big = 1e9
    u0 = np.where(ok, u, big).min(1)
    u1 = np.where(ok, u, -big).max(1)
    v0 = np.where(ok, v, big).min(1)
    v1 = np.where(ok, v, -big).max(1)
    valid = ok.any(1)
    rect = np.stack([np.floor(v0), np.ceil(v1) + 1, np.floor(u0), np.ceil(u1) + 1], axis=1)
    rect = np.clip(rect, [0, 0, 0, 0], [cam.height, cam.height, cam.width, cam.width]).astype(np.int64)
    valid &= (rect[:, 1] > rect[:, 0]) & (rect[:, 3] > rect[:, 2])
    zmin = np.where(ok, pts[..., 2], np.inf).min(1)
    return rect, valid, zmin


def _bike_mask(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Opaque parts of a bicycle side view (local x forward, z up, metres): tyres and frame."""
    keep = np.zeros(x.shape, bool)
    for wx in (-0.55, 0.55):
        r = np.hypot(x - wx, z - 0.34)
        keep |= np.abs(r - 0.31) < 0.045
        keep |= r < 0.05
    segs = ((-0.55, 0.34, 0.0, 0.32), (0.0, 0.32, -0.12, 0.82), (-0.12, 0.82, -0.55, 0.34), (0.0, 0.32, 0.48, 0.8),
            (-0.12, 0.78, 0.48, 0.8), (0.48, 0.8, 0.55, 0.34), (-0.22, 0.86, 0.0, 0.86), (0.44, 0.8, 0.5, 1.0))
    for x0, z0, x1, z1 in segs:
        ex, ez = x1 - x0, z1 - z0
        tt = np.clip(((x - x0) * ex + (z - z0) * ez) / (ex * ex + ez * ez), 0.0, 1.0)
        keep |= np.hypot(x - x0 - tt * ex, z - z0 - tt * ez) < 0.03
    return keep


def cast_prims(cam: Camera, prims: Prims, buf: Buffers, near_m: float, first_index: int = 0) -> None:
    """Intersect ``prims`` with the camera rays and update ``buf`` where they are nearer.

    Primitives go front to back (by the nearest point of their bounding box), so one whose
    rectangle is already covered by nearer surfaces is skipped without a ray test.
    """
    rects, valid, zmin = screen_rects(cam, prims, near_m)
    order = np.flatnonzero(valid)
    order = order[np.argsort(zmin[order], kind="stable")]
    for i in order:
        r0, r1, c0, c1 = rects[i]
        rows, cols = slice(r0, r1), slice(c0, c1)
        if zmin[i] >= buf.t[rows, cols].max():
            continue
        cy, sy = np.cos(prims.yaw[i]), np.sin(prims.yaw[i])
        R_lw = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
        o = [float(v) for v in R_lw @ (cam.c_w - prims.center[i])]
        d = cam.dirs(R_lw @ cam.R_wc, rows, cols, f32=True)
        hx, hy, hz = (float(v) for v in prims.half[i])
        kind = prims.kind[i]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if kind == BOX:
                tn = np.full(d[0].shape, -np.inf, np.float32)
                tf = np.full(d[0].shape, np.inf, np.float32)
                face = np.zeros(d[0].shape, np.int8)
                for k, hk in enumerate((hx, hy, hz)):
                    inv = 1.0 / np.where(np.abs(d[k]) < 1e-12, np.float32(1e-12), d[k])
                    t1, t2 = (-hk - o[k]) * inv, (hk - o[k]) * inv
                    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
                    better = lo > tn
                    face = np.where(better, 2 * k + (d[k] < 0), face).astype(np.int8)
                    tn = np.maximum(tn, lo)
                    tf = np.minimum(tf, hi)
                hit = (tn <= tf) & (tn > near_m)
                t = tn
                if prims.material[i] == Material.BIKE and np.any(hit):
                    xl, zl = o[0] + t * d[0], o[2] + t * d[2] + hz
                    side = (face == 2) | (face == 3)
                    hit &= ~side | _bike_mask(xl, zl)
            elif kind == CYLINDER:
                a = d[0] ** 2 + d[1] ** 2
                b = o[0] * d[0] + o[1] * d[1]
                cc = o[0] ** 2 + o[1] ** 2 - hx * hx
                disc = b * b - a * cc
                t = (-b - np.sqrt(np.maximum(disc, 0.0))) / np.maximum(a, np.float32(1e-18))
                zt = o[2] + t * d[2]
                hit = (disc >= 0) & (t > near_m) & (np.abs(zt) <= hz)
                face = np.zeros(d[0].shape, np.int8)
                if o[2] > hz:  # looking down onto the top cap
                    tc = (hz - o[2]) / d[2]
                    in_cap = (tc > near_m) & ((o[0] + tc * d[0]) ** 2 + (o[1] + tc * d[1]) ** 2 <= hx * hx) & ~hit
                    t = np.where(in_cap, tc, t)
                    face = np.where(in_cap, 5, face).astype(np.int8)
                    hit |= in_cap
            else:  # ELLIPSOID
                ds = (d[0] / hx, d[1] / hy, d[2] / hz)
                os_ = (o[0] / hx, o[1] / hy, o[2] / hz)
                a = ds[0] ** 2 + ds[1] ** 2 + ds[2] ** 2
                b = os_[0] * ds[0] + os_[1] * ds[1] + os_[2] * ds[2]
                cc = os_[0] ** 2 + os_[1] ** 2 + os_[2] ** 2 - 1.0
                disc = b * b - a * cc
                t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
                hit = (disc >= 0) & (t > near_m)
                face = np.zeros(d[0].shape, np.int8)
        tb = buf.t[rows, cols]
        win = hit & (t < tb)
        if not np.any(win):
            continue
        tb[win] = t[win]
        buf.prim[rows, cols][win] = first_index + i
        buf.face[rows, cols][win] = face[win]
