"""``--depth fused``: the network's depth where the geometry confirms it, the geometry where it does not.

Rule, per pixel (``geo`` = :func:`~skyeye_core.depth.geometric.geometric_depth`, ``net`` = ``depth_pred/``):

0. flat classes (road, sidewalk, terrain) with ``flat_geometry``: **geo** (the plane is exact up to the curb
   height; a network within 15 % of it still moves a road point 4 m at 30 m);
1. both known and ``|net - geo| <= agree_rel * geo``: **net** (the network agrees with the ground plane);
2. ``geo`` known otherwise (the network disagrees, or has no depth there): **geo**;
2b. ``shape_classes`` (vertical classes standing on the ground, so ``geo`` is their stixel depth): **geo times the
   network's depth ratio to the run's lowest pixel**, clipped to ``[1, shape_max_ratio]``: the stixel puts every
   pixel of a column at its ground contact (a car's roof and bonnet land on its visible face); the network, whose
   error is mostly one scale per object, says how much farther each pixel is than the contact, and the geometry keeps
   the scale. Nothing of a run standing on the ground is nearer than its contact, hence the lower clip. It takes
   precedence over rule 1 (a network that agrees with the stixel lends only its ratio there too);
3. ``geo`` unknown, a vertical class (a facade above a car, a run on the image's bottom edge): **net** when
   ``fill_vertical`` (the only depth there is; ``fill_classes`` narrows it to some classes), else none; flat
   classes and sky/unknown: none.

So everything the geometry can place is within ``agree_rel`` of it, and the network only adds what the
geometry cannot see.

**Geometry check** (``geometry_check_log``): before the rule, the frame's road pixels with both depths (3-40 m of
geometry, at least ``geometry_check_min_px``) compare the two; when the median ``|log(net / geo)|`` exceeds the
threshold the ground plane of the extrinsics does not fit the image (a miscalibrated pitch, a slope) and the frame
takes the network's depth on every pixel it has one. A 1 degree pitch error moves the road's geometric depth by
11-21 % (log) at 10-20 m; the network's road depth is within 1.5 % of a correct plane (tuning towns 15 and 20:
|median log ratio| <= 0.014 per frame), so 0.07 separates them. numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..classes import FV_CLASSES
from .geometric import FLAT_FV, VERTICAL_FV, run_bottom_rows

__all__ = ["FusedDepthConfig", "fuse_depth", "fuse_depth_checked", "ground_disagreement", "geometry_rejected"]

_ROAD = FV_CLASSES.index("road")


@dataclass(frozen=True)
class FusedDepthConfig:
    """Attributes:
        agree_rel: relative tolerance within which the network's depth counts as agreeing with the geometry.
        fill_vertical: vertical-class pixels without a ground contact take the network's depth.
        fill_classes: with ``fill_vertical``, only these vertical classes (FV names) are filled; None = all of them.
        flat_geometry: flat-class pixels always take the geometry (rule 0).
        shape_classes: vertical FV classes whose stixel depth is shaped by the network's depth ratio to the run's
            contact pixel (rule 2b); None = none.
        shape_max_ratio: the largest factor rule 2b may put on a stixel depth (>= 1).
        geometry_check_log: median ``|log(net / geo)|`` on the road above which a frame's geometry is rejected
            (the network's depth everywhere); None = no check.
        geometry_check_min_px: road pixels with both depths needed for the check (fewer: no check).
        recalibrate_deg: used by the pseudolabel runner, not per frame: when the road plane of the network's depth
            over the drive (:func:`skyeye_core.depth.ground_fit.estimate_ground`) is tilted by more than this
            (pitch or roll, degrees) from the extrinsics' ground plane, the geometry of every frame (and the camera
            poses of the lift) use the corrected extrinsics; None = never.
    """

    agree_rel: float = 0.15
    fill_vertical: bool = False
    fill_classes: tuple[str, ...] | None = None
    flat_geometry: bool = True
    shape_classes: tuple[str, ...] | None = None
    shape_max_ratio: float = 1.5
    geometry_check_log: float | None = 0.07
    geometry_check_min_px: int = 500
    recalibrate_deg: float | None = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.agree_rel) and self.agree_rel >= 0):
            raise ValueError(f"agree_rel must be >= 0, got {self.agree_rel}")
        if self.geometry_check_log is not None and not self.geometry_check_log > 0:
            raise ValueError(f"geometry_check_log must be > 0 or None, got {self.geometry_check_log}")
        names = [FV_CLASSES[i] for i in VERTICAL_FV]
        for key in ("fill_classes", "shape_classes"):
            bad = [c for c in (getattr(self, key) or ()) if c not in names]
            if bad:
                raise ValueError(f"{key}: {bad[0]!r} is not a vertical FV class; expected some of {names}")
        if not (math.isfinite(self.shape_max_ratio) and self.shape_max_ratio >= 1.0):
            raise ValueError(f"shape_max_ratio must be >= 1, got {self.shape_max_ratio}")
        if self.recalibrate_deg is not None and not (math.isfinite(self.recalibrate_deg) and self.recalibrate_deg > 0):
            raise ValueError(f"recalibrate_deg must be > 0 degrees or None, got {self.recalibrate_deg}")
        if self.geometry_check_min_px < 1:
            raise ValueError(f"geometry_check_min_px must be >= 1, got {self.geometry_check_min_px}")


def ground_disagreement(geo_m: np.ndarray, net_m: np.ndarray, fv_labels: np.ndarray, min_px: int = 500) -> float | None:
    """Median ``log(net / geo)`` over the road pixels with both depths and geometry in 3-40 m (> 0: the network
    sees the road farther than the extrinsics' ground plane), or None with fewer than ``min_px`` such pixels."""
    geo, net = np.asarray(geo_m, np.float32), np.asarray(net_m, np.float32)
    m = (np.asarray(fv_labels) == _ROAD) & (geo > 3.0) & (geo < 40.0) & (net > 0) & np.isfinite(net)
    if int(m.sum()) < min_px:
        return None
    return float(np.median(np.log(net[m] / geo[m])))


def geometry_rejected(geo_m: np.ndarray, net_m: np.ndarray, fv_labels: np.ndarray,
                      cfg: FusedDepthConfig = FusedDepthConfig()) -> bool:
    """Whether the geometry check rejects this frame's geometric depth (see the module doc)."""
    if cfg.geometry_check_log is None:
        return False
    g = ground_disagreement(geo_m, net_m, fv_labels, cfg.geometry_check_min_px)
    return g is not None and abs(g) > cfg.geometry_check_log


def fuse_depth(geo_m: np.ndarray, net_m: np.ndarray, fv_labels: np.ndarray,
               cfg: FusedDepthConfig = FusedDepthConfig()) -> np.ndarray:
    """Fused z-depth (H, W) float32 metres, 0 = none (:func:`fuse_depth_checked` without the verdict)."""
    return fuse_depth_checked(geo_m, net_m, fv_labels, cfg)[0]


def fuse_depth_checked(geo_m: np.ndarray, net_m: np.ndarray, fv_labels: np.ndarray,
                       cfg: FusedDepthConfig = FusedDepthConfig()) -> tuple[np.ndarray, bool]:
    """``(fused z-depth (H, W) float32 metres (0 = none), whether the geometry check rejected the frame)``.

    Args:
        geo_m: (H, W) geometric depth, 0 = none.
        net_m: (H, W) network depth (0 or non-finite = none), the same size.
        fv_labels: (H, W) uint8 FV ids.
    """
    geo = np.asarray(geo_m, dtype=np.float32)
    net = np.nan_to_num(np.asarray(net_m, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if geo.shape != net.shape or geo.shape != np.shape(fv_labels):
        raise ValueError(f"fuse_depth: shapes differ: geometry {geo.shape}, network {net.shape}, "
                         f"labels {np.shape(fv_labels)}")
    lab = np.asarray(fv_labels, dtype=np.uint8)
    if geometry_rejected(geo, net, lab, cfg):
        return net, True  # nan_to_num made it a fresh array
    has_geo = geo > 0
    agree = has_geo & (net > 0) & (np.abs(net - geo) <= cfg.agree_rel * geo)
    if cfg.flat_geometry:
        lut_f = np.zeros(256, bool)
        lut_f[list(FLAT_FV)] = True
        agree &= ~lut_f[lab]
    out = np.where(agree, net, np.where(has_geo, geo, 0.0)).astype(np.float32)
    if cfg.shape_classes:
        _shape_stixels(out, geo, net, lab, cfg)
    if cfg.fill_vertical:
        lut = np.zeros(256, bool)
        lut[list(VERTICAL_FV) if cfg.fill_classes is None else [FV_CLASSES.index(c) for c in cfg.fill_classes]] = True
        fill = ~has_geo & lut[lab] & (net > 0)
        out[fill] = net[fill]
    return out, False


def _shape_stixels(out: np.ndarray, geo: np.ndarray, net: np.ndarray, lab: np.ndarray, cfg: FusedDepthConfig) -> None:
    """Rule 2b in place on ``out`` (H, W): ``geo * clip(net / net[run bottom], 1, shape_max_ratio)`` on the pixels of
    ``cfg.shape_classes`` with geometric depth and network depth at the pixel and at its run's lowest pixel."""
    lut = np.zeros(256, bool)
    lut[[FV_CLASSES.index(c) for c in cfg.shape_classes]] = True
    h, w = lab.shape
    bottom = run_bottom_rows(lab).ravel() * w + np.tile(np.arange(w), h)  # flat index of each run's lowest pixel
    net_b = net.ravel().take(bottom).reshape(h, w)
    m = lut[lab] & (geo > 0) & (net > 0) & (net_b > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.clip(net[m] / net_b[m], 1.0, cfg.shape_max_ratio)
    out[m] = geo[m] * ratio.astype(np.float32)
