"""``--depth fused``: the network's depth where the geometry confirms it, the geometry where it does not.

Rule, per pixel (``geo`` = :func:`~skyeye_core.depth.geometric.geometric_depth`, ``net`` = ``depth_pred/``):

0. flat classes (road, sidewalk, terrain) with ``flat_geometry``: **geo** (the plane is exact up to the curb
   height; a network within 15 % of it still moves a road point 4 m at 30 m);
1. both known and ``|net - geo| <= agree_rel * geo``: **net** (the network agrees with the ground plane);
2. ``geo`` known otherwise (the network disagrees, or has no depth there): **geo**;
3. ``geo`` unknown, a vertical class (a facade above a car, a run on the image's bottom edge): **net** when
   ``fill_vertical`` (the only depth there is), else none; flat classes and sky/unknown: none.

So everything the geometry can place is within ``agree_rel`` of it, and the network only adds what the
geometry cannot see. numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometric import FLAT_FV, VERTICAL_FV

__all__ = ["FusedDepthConfig", "fuse_depth"]


@dataclass(frozen=True)
class FusedDepthConfig:
    """Attributes:
        agree_rel: relative tolerance within which the network's depth counts as agreeing with the geometry.
        fill_vertical: vertical-class pixels without a ground contact take the network's depth.
        flat_geometry: flat-class pixels always take the geometry (rule 0).
    """

    agree_rel: float = 0.15
    fill_vertical: bool = False
    flat_geometry: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.agree_rel) and self.agree_rel >= 0):
            raise ValueError(f"agree_rel must be >= 0, got {self.agree_rel}")


def fuse_depth(geo_m: np.ndarray, net_m: np.ndarray, fv_labels: np.ndarray,
               cfg: FusedDepthConfig = FusedDepthConfig()) -> np.ndarray:
    """Fused z-depth (H, W) float32 metres, 0 = none.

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
    has_geo = geo > 0
    agree = has_geo & (net > 0) & (np.abs(net - geo) <= cfg.agree_rel * geo)
    lab = np.asarray(fv_labels, dtype=np.uint8)
    if cfg.flat_geometry:
        lut_f = np.zeros(256, bool)
        lut_f[list(FLAT_FV)] = True
        agree &= ~lut_f[lab]
    out = np.where(agree, net, np.where(has_geo, geo, 0.0)).astype(np.float32)
    if cfg.fill_vertical:
        lut = np.zeros(256, bool)
        lut[list(VERTICAL_FV)] = True
        fill = ~has_geo & lut[lab] & (net > 0)
        out[fill] = net[fill]
    return out
