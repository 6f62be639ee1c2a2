"""Step 6b, boxes: an oriented box per cluster from its ellipse, extents clamped by class priors, rasterised.

Ground-plane coordinates are the grid's ``(x, z)`` (x right, z forward), metres; a heading is the angle of the
box's length axis from +x towards +z. Only one or two sides of an object are seen, so fits come out short:
* the box axis is the ellipse's, unless the points' principal axis or their minimum-area rectangle's axis bounds
  them more tightly (a cluster seen from one side is nearly collinear, and conics through collinear points are
  arbitrary; one seen from two sides is an L, which tilts both the ellipse and the principal axis);
* the length runs along that axis or across it, whichever puts the observed extents closer (log ratio) to the
  class priors; extents under half the minimum width count as unobserved (a car seen from behind shows a 1.8 m
  "major" axis that is really its width);
* the observed extent along each axis is either the ellipse's (``2a x 2b``) or the span of the cluster's points
  (1st..99th percentile, robust to stray points); a too-short extent grows to the prior minimum on the side away
  from the camera (the unseen side), a too-long one is cut to the prior maximum from its near end (the face seen at
  t0; what lies beyond is smeared motion or depth noise).
Boxes are rasterised exactly (cells whose centre is inside) in the BEV tensor view.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry import GridSpec
from .ellipse import Ellipse

__all__ = ["Box", "box_from_cluster", "box_corners", "rasterise_boxes", "pca_ellipse"]

@dataclass(frozen=True)
class Box:
    """Oriented box on the ground: centre ``(cx_m, cz_m)``, ``length_m`` along ``heading_rad``, ``width_m`` across."""

    cx_m: float
    cz_m: float
    length_m: float
    width_m: float
    heading_rad: float
    bev_id: int


def pca_ellipse(points_xz: np.ndarray) -> Ellipse:
    """Fallback ellipse from the points' covariance (2-sigma semi-axes), when RANSAC finds none."""
    p = np.asarray(points_xz, dtype=np.float64)
    m = p.mean(axis=0)
    cov = np.cov((p - m).T) if len(p) > 1 else np.zeros((2, 2))
    lam, vec = np.linalg.eigh(cov + 1e-9 * np.eye(2))
    th = float(np.arctan2(vec[1, 1], vec[0, 1]))
    th = (th + np.pi / 2) % np.pi - np.pi / 2
    return Ellipse(float(m[0]), float(m[1]), 2 * float(np.sqrt(lam[1])), 2 * float(np.sqrt(lam[0])), th, len(p))


def _range_cost(obs: float, lo: float, hi: float, seen_m: float) -> float:
    """Log-distance of an observed extent to its prior range; an extent under ``seen_m`` is unobserved (free)."""
    if obs > hi:
        return float(np.log(obs / hi))
    if obs < lo and obs >= seen_m:
        return float(np.log(lo / obs))
    return 0.0


def _spans(p: np.ndarray, heading: float, percentile: float) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    u = np.array([np.cos(heading), np.sin(heading)])
    v = np.array([-u[1], u[0]])
    iu = tuple(float(t) for t in np.percentile(p @ u, [percentile, 100 - percentile]))
    iv = tuple(float(t) for t in np.percentile(p @ v, [percentile, 100 - percentile]))
    return u, v, iu, iv


def _fit_interval(lo_obs: float, hi_obs: float, prior: tuple[float, float], away_sign: float, grow_away: bool) -> tuple[float, float]:
    """Clamp interval [lo_obs, hi_obs] along an axis to the prior length range."""
    span = hi_obs - lo_obs
    pmin, pmax = prior
    if span < pmin:
        grow = pmin - span
        if grow_away and away_sign > 0:
            return lo_obs, hi_obs + grow
        if grow_away and away_sign < 0:
            return lo_obs - grow, hi_obs
        return lo_obs - grow / 2, hi_obs + grow / 2
    if span > pmax:
        if grow_away and away_sign > 0:  # keep the near face (seen at t0), cut the far end
            return lo_obs, lo_obs + pmax
        if grow_away and away_sign < 0:
            return hi_obs - pmax, hi_obs
        c = 0.5 * (lo_obs + hi_obs)
        return c - pmax / 2, c + pmax / 2
    return lo_obs, hi_obs


def box_from_cluster(
    points_xz: np.ndarray,
    ellipse: Ellipse | None,
    bev_id: int,
    length_prior_m: tuple[float, float],
    width_prior_m: tuple[float, float],
    *,
    camera_xz: tuple[float, float] = (0.0, 0.0),
    grow_away: bool = True,
    extent_from: str = "points",
    percentile: float = 1.0,
) -> Box:
    """Box of one cluster (see the module docstring).

    Args:
        points_xz: (N, 2) the cluster's ground-plane points, metres.
        ellipse: its fitted ellipse (None: the PCA ellipse of the points is used).
        extent_from: ``"points"`` (percentile span of the points) or ``"ellipse"`` (2a x 2b about its centre).
    """
    p = np.asarray(points_xz, dtype=np.float64).reshape(-1, 2)
    if extent_from not in ("points", "ellipse"):
        raise ValueError(f"extent_from must be 'points' or 'ellipse', got {extent_from!r}")
    e = ellipse if ellipse is not None else pca_ellipse(p)
    axis = e.theta
    if extent_from == "points":
        # Near-collinear clusters (one side seen) give arbitrary conics and L-shaped ones (two sides) tilted
        # ellipses: keep the ellipse axis unless the principal axis or the minimum-area rectangle's axis bounds the
        # points more tightly (trimmed bounding-rectangle area).
        cands = [e.theta, pca_ellipse(p).theta]
        if len(p) >= 3:
            cands.append(float(np.deg2rad(cv2.minAreaRect(p.astype(np.float32).reshape(-1, 1, 2))[2])))
        areas = []
        for th in cands:
            _, _, iu, iv = _spans(p, th, percentile)
            areas.append((iu[1] - iu[0]) * (iv[1] - iv[0]))
        axis = cands[int(np.argmin(np.asarray(areas) - 1e-9 * (np.arange(len(cands)) == 0)))]
    seen_m = 0.5 * width_prior_m[0]
    best = None
    for k, heading in enumerate((axis, axis + np.pi / 2)):
        if extent_from == "ellipse":
            u = np.array([np.cos(heading), np.sin(heading)])
            v = np.array([-u[1], u[0]])
            c = np.array([e.cx, e.cy])
            half_u, half_v = (e.a, e.b) if k == 0 else (e.b, e.a)
            iu = (float(c @ u) - half_u, float(c @ u) + half_u)
            iv = (float(c @ v) - half_v, float(c @ v) + half_v)
        else:
            u, v, iu, iv = _spans(p, heading, percentile)
        cost = _range_cost(iu[1] - iu[0], *length_prior_m, seen_m) + _range_cost(iv[1] - iv[0], *width_prior_m, seen_m)
        if best is None or cost < best[0] - 1e-9:
            best = (cost, heading, u, v, iu, iv)
    _, heading, u, v, iu, iv = best
    centre_obs = 0.5 * (iu[0] + iu[1]) * u + 0.5 * (iv[0] + iv[1]) * v
    away = centre_obs - np.asarray(camera_xz, dtype=np.float64)
    iu = _fit_interval(iu[0], iu[1], length_prior_m, float(away @ u), grow_away)
    iv = _fit_interval(iv[0], iv[1], width_prior_m, float(away @ v), grow_away)
    centre = 0.5 * (iu[0] + iu[1]) * u + 0.5 * (iv[0] + iv[1]) * v
    heading = (heading + np.pi / 2) % np.pi - np.pi / 2
    return Box(float(centre[0]), float(centre[1]), float(iu[1] - iu[0]), float(iv[1] - iv[0]), float(heading), int(bev_id))


def box_corners(box: Box) -> np.ndarray:
    """(4, 2) ground-plane corners ``(x, z)`` of ``box``, metres, in order around the box."""
    u = np.array([np.cos(box.heading_rad), np.sin(box.heading_rad)])
    v = np.array([-u[1], u[0]])
    hl, hw = box.length_m / 2, box.width_m / 2
    c = np.array([box.cx_m, box.cz_m])
    return np.stack([c + hl * u + hw * v, c - hl * u + hw * v, c - hl * u - hw * v, c + hl * u - hw * v])


def rasterise_boxes(boxes: list[Box], grid: GridSpec, out_zx: np.ndarray) -> np.ndarray:
    """Paint ``boxes`` (in order; later on top) into the BEV tensor view ``out_zx`` (Z, X) uint8, in place.

    A cell is painted when its centre lies strictly inside the box.
    """
    cell = grid.bev_cell_m
    nz, nx = out_zx.shape
    for b in boxes:
        xz = box_corners(b)
        c0 = max(int(np.floor((xz[:, 0].min() - grid.x_min_m) / cell)), 0)
        c1 = min(int(np.ceil((xz[:, 0].max() - grid.x_min_m) / cell)), nx)
        r0 = max(int(np.floor((xz[:, 1].min() - grid.z_min_m) / cell)), 0)
        r1 = min(int(np.ceil((xz[:, 1].max() - grid.z_min_m) / cell)), nz)
        if c1 <= c0 or r1 <= r0:
            continue
        x = grid.x_min_m + (np.arange(c0, c1) + 0.5) * cell - b.cx_m
        z = grid.z_min_m + (np.arange(r0, r1) + 0.5) * cell - b.cz_m
        ch, sh = np.cos(b.heading_rad), np.sin(b.heading_rad)
        along = z[:, None] * sh + x[None, :] * ch
        across = z[:, None] * ch - x[None, :] * sh
        inside = (np.abs(along) < b.length_m / 2) & (np.abs(across) < b.width_m / 2)
        out_zx[r0:r1, c0:c1][inside] = b.bev_id
    return out_zx
