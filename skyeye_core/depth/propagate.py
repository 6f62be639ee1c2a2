"""Geometric depth carried forward from earlier frames of a drive (issue 21: near vehicles without ground contact).

The geometric source (:mod:`.geometric`) places a vertical object only where the frame sees it stand on the ground.
A parked car close beside the lane is cut by the image's bottom edge and gets nothing, although a few frames
earlier the same car stood farther ahead with its contact in view. For a static scene the odometry carries that
earlier depth into the current frame exactly: lift each earlier frame's geometric depth to 3-D points, move them
with ``T_tgt_src`` (odometry), project them with the target's intrinsics and keep the nearest point per pixel.

Moving objects break that assumption (they moved between the frames), so a pixel keeps a carried depth only when
it is **consistent**: at least ``min_sources`` of the earlier frames land on it, agreeing within ``agree_rel`` of
their median, and each landing point has the target pixel's FV class (a car point on a car pixel). A moving car is
seen from each earlier frame at a different place along its path, so its carried depths disagree and are dropped.

Points are splatted as squares whose side grows with the magnification ``z_src / z_tgt`` (odd sides: 1 below 1.5, 3 below 3.5, ...) (an object twice as near
covers twice the pixels), so approaching objects come out without holes. Pixel centres are at integer ``(u, v)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..classes import FV_CLASSES
from ..geometry import relative_T_cami_cam0

__all__ = ["PROPAGATE_FV", "carry_depth", "propagated_depth", "carried_into"]

PROPAGATE_FV: tuple[int, ...] = tuple(FV_CLASSES.index(n) for n in ("building", "vegetation", "car", "truck"))
_MAX_HALF_PX = 4  # splat half-size cap: a point covers at most 9x9 pixels


def carry_depth(depth_src_m: np.ndarray, labels_src: np.ndarray, K_src: np.ndarray, T_tgt_src: np.ndarray,
                labels_tgt: np.ndarray, K_tgt: np.ndarray | None = None,
                classes: tuple[int, ...] = PROPAGATE_FV) -> np.ndarray:
    """One earlier frame's depth in the target frame (nearest point per pixel, class-consistent).

    Args:
        depth_src_m: (H, W) z-depth of the source frame in metres (0 = none), e.g. its geometric depth.
        labels_src: (H, W) uint8 FV labels of the source frame.
        K_src: (3, 3) intrinsics of the source frame (the size of ``depth_src_m``).
        T_tgt_src: (4, 4) carries source-camera points into the target camera (``relative_T_cami_cam0(src, tgt)``).
        labels_tgt: (H, W) uint8 FV labels of the target frame.
        K_tgt: (3, 3) intrinsics of the target frame (the size of ``labels_tgt``); None = ``K_src``.
        classes: FV ids that are carried.
    Returns:
        (H, W) float32 z-depth in the target camera, metres; 0 where no point of the source lands.
    """
    h, w = labels_tgt.shape
    keep = (depth_src_m > 0) & np.isin(labels_src, classes)
    vs, us = np.nonzero(keep)
    out = np.zeros((h, w), np.float32)
    if vs.size == 0:
        return out
    z_s = depth_src_m[vs, us].astype(np.float64)
    K_tgt = K_src if K_tgt is None else K_tgt
    Kinv = np.linalg.inv(np.asarray(K_src, np.float64))
    rays = np.stack([us, vs, np.ones_like(us)], axis=1).astype(np.float64) @ Kinv.T
    p = (rays * z_s[:, None]) @ T_tgt_src[:3, :3].T + T_tgt_src[:3, 3]
    z_t = p[:, 2]
    ok = z_t > 0.1
    p, z_t, z_s, cls = p[ok], z_t[ok], z_s[ok], labels_src[vs[ok], us[ok]]
    uvw = p @ np.asarray(K_tgt, np.float64).T
    u = np.rint(uvw[:, 0] / z_t).astype(np.int64)
    v = np.rint(uvw[:, 1] / z_t).astype(np.int64)
    half = np.clip(np.floor(0.5 * z_s / z_t + 0.25), 0, _MAX_HALF_PX).astype(np.int64)  # side ~ magnification
    best = np.full(h * w, np.inf)
    for r in np.unique(half):  # points of one splat size together: most are single pixels
        pick = half == r
        ur, vr, zr, cr = u[pick], v[pick], z_t[pick], cls[pick]
        for dv in range(-r, r + 1):
            for du in range(-r, r + 1):
                uu, vv = ur + du, vr + dv
                inside = (uu >= 0) & (uu < w) & (vv >= 0) & (vv < h)
                uu, vv = uu[inside], vv[inside]
                same = labels_tgt[vv, uu] == cr[inside]
                np.minimum.at(best, vv[same] * w + uu[same], zr[inside][same])
    hit = np.isfinite(best)
    out.reshape(-1)[hit] = best[hit]
    return out


def propagated_depth(carried: list[np.ndarray], min_sources: int = 2, agree_rel: float = 0.1) -> np.ndarray:
    """Combine the carried depths of several earlier frames (:func:`carry_depth`) into one consistent map.

    Args:
        carried: S maps (H, W) float32 metres, 0 = none.
        min_sources: sources that must land on a pixel and agree (within ``agree_rel``) with their median.
        agree_rel: relative agreement, ``|z - median| <= agree_rel * median``.
    Returns:
        (H, W) float32 metres, the median of the agreeing sources; 0 where fewer than ``min_sources`` agree.
    """
    if not carried or min_sources < 1 or not agree_rel > 0:
        raise ValueError(f"propagated_depth: need carried maps, min_sources >= 1 and agree_rel > 0, got "
                         f"{len(carried)} maps, {min_sources}, {agree_rel}")
    z = np.stack(carried).astype(np.float32)
    z = np.where(z > 0, z, np.nan)
    count = np.sum(np.isfinite(z), axis=0)
    out = np.zeros(z.shape[1:], np.float32)
    enough = count >= min_sources
    if not enough.any():
        return out
    zs = z[:, enough]
    med = np.nanmedian(zs, axis=0)
    agree = np.abs(zs - med) <= agree_rel * med
    n_agree = np.sum(agree, axis=0)
    good = n_agree >= min_sources
    med_agree = np.nanmedian(np.where(agree, zs, np.nan)[:, good], axis=0)
    vals = np.zeros(zs.shape[1], np.float32)
    vals[good] = med_agree
    out[enough] = vals
    return out


def carried_into(ex: Any, index: int, geo_label: Callable[[int], tuple[np.ndarray, np.ndarray]],
                 offsets: tuple[int, ...], min_sources: int = 2, agree_rel: float = 0.1) -> np.ndarray:
    """The consistent depth carried into frame ``index`` of extract ``ex`` from its frames at ``offsets``.

    Args:
        ex: a :class:`skyeye_core.data.extract.Extract` (its frames' scenes and odometry poses, ``K_of``).
        geo_label: frame index -> ``(geometric depth (H, W) metres, FV labels (H, W))`` at the extract's size.
        offsets: earlier frames (negative offsets); those outside the extract or the frame's scene are skipped.
    Returns:
        (H, W) float32 metres (:func:`propagated_depth`); 0 everywhere when fewer than ``min_sources`` frames exist.
    """
    fr = ex.frames
    f = fr[index]
    lab = geo_label(index)[1]
    maps = [carry_depth(*geo_label(j), ex.K_of(j), relative_T_cami_cam0(fr[j].T_odom_cam, f.T_odom_cam), lab,
                        ex.K_of(index))
            for j in (index + o for o in offsets) if 0 <= j < len(fr) and fr[j].scene == f.scene]
    if len(maps) < min_sources:
        return np.zeros(lab.shape, np.float32)
    return propagated_depth(maps, min_sources, agree_rel)
