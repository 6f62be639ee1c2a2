"""Probe (issue 21): could stixel depth be carried along a connected vehicle region to the near vehicle pixels
that have none? For every 8-connected car / truck region of an FV label image, each column without a stixel gets
``1/z = a r_x + b r_y + c`` (a plane in ray space, exact for a planar face at any pitch) fitted to the stixel pixels
of its 6 nearest stixel columns in the region (a constant if they span < 2 px; none farther from them than 2x their
span, at least 8 px). Frames without FV labels or depth GT are skipped. Scored
against depth GT on vehicle pixels within 10 m that have no stixel, beside the bottom-edge bound and the stixels.
Labels and GT only, no network. Usage::

    python benchmarks/probe_vehicle_prior.py EXTRACT [--every 10] [--out OUT.json]
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from skyeye_core.atomic import atomic_write_text
from skyeye_core.classes import FV_CLASSES
from skyeye_core.data.extract import Extract
from skyeye_core.depth.config import LossConfig
from skyeye_core.depth.geometric import bottom_edge_bound, geometric_depth, ground_rays

VEHICLES = tuple(FV_CLASSES.index(c) for c in ("car", "truck"))
# the classes the depth training puts under the bottom-edge hinge (one owner: the loss config)
EDGE_CLASSES = tuple(FV_CLASSES.index(c) for c in LossConfig().edge_hinge_classes)


def extend_stixels(labels: np.ndarray, geo_m: np.ndarray, K: np.ndarray, k_cols: int = 6,
                   max_extrap: float = 2.0) -> np.ndarray:
    """(H, W) float32 depth carried from the stixels of each vehicle region to its pixels without one (0 = none)."""
    h, w = labels.shape
    centre, _ = ground_rays(K, (h, w))
    rx, ry = centre[..., 0], centre[..., 1]
    out = np.zeros((h, w), np.float32)
    for c in VEHICLES:
        n, comp = cv2.connectedComponents((labels == c).astype(np.uint8), connectivity=8)
        for i in range(1, n):
            region = comp == i
            has = region & (geo_m > 0)
            need = region & (geo_m <= 0)
            if not has.any() or not need.any():
                continue
            cols_has = np.flatnonzero(has.any(0))
            for u in np.flatnonzero(need.any(0)):
                near = cols_has[np.argsort(np.abs(cols_has - u), kind="stable")[:k_cols]]
                span = int(near.max() - near.min())
                if np.abs(near - u).min() > max_extrap * max(span, 4):
                    continue
                vv, jj = np.nonzero(has[:, near])
                uu = near[jj]
                inv = 1.0 / geo_m[vv, uu]
                rows = np.flatnonzero(need[:, u])
                if span < 2:
                    pinv = np.full(rows.size, inv.mean())
                else:
                    A = np.stack([rx[vv, uu], ry[vv, uu], np.ones_like(inv)], 1)
                    a, b, c0 = np.linalg.lstsq(A, inv, rcond=None)[0]
                    pinv = a * rx[rows, u] + b * ry[rows, u] + c0
                ok = pinv > 1.0 / 80.0
                out[rows[ok], u] = 1.0 / pinv[ok]
    return out


def _rel(est: np.ndarray, gt: np.ndarray) -> np.ndarray:
    return np.abs(est - gt) / gt


def probe(extract: str, every: int = 10, near_m: float = 10.0) -> dict:
    ex = Extract(extract)
    errs: dict[str, list[np.ndarray]] = {k: [] for k in ("prior", "prior_clamped", "bound", "stixel")}
    n_need = n_cov = 0
    t_s = 0.0
    frames = ex.frames[::every]
    for f in frames:
        lab, gt, K = ex.fv_semantic(f.index), ex.depth_gt(f.index), ex.K_of(f.index)
        if lab is None or gt is None:
            continue
        geo = geometric_depth(lab, K, ex.T_base_cam)
        t0 = time.perf_counter()
        prior = extend_stixels(lab, geo, K)
        t_s += time.perf_counter() - t0
        bound = bottom_edge_bound(lab, K, ex.T_base_cam, EDGE_CLASSES)
        veh = np.isin(lab, VEHICLES) & (gt > 0) & (gt <= near_m)
        need = veh & (geo <= 0)
        cov = need & (prior > 0)
        n_need += int(need.sum())
        n_cov += int(cov.sum())
        errs["prior"].append(_rel(prior[cov], gt[cov]))
        clamped = np.where(bound[cov] > 0, np.minimum(prior[cov], 1.1 * bound[cov]), prior[cov])
        errs["prior_clamped"].append(_rel(clamped, gt[cov]))
        nb = need & (bound > 0)
        errs["bound"].append(_rel(bound[nb], gt[nb]))
        st = veh & (geo > 0)
        errs["stixel"].append(_rel(geo[st], gt[st]))
    res: dict = {"extract": str(extract), "every": every, "frames": len(frames), "near_m": near_m,
                 "near_vehicle_px_without_stixel": n_need, "prior_coverage": round(n_cov / max(n_need, 1), 4),
                 "extend_ms_per_frame": round(1000 * t_s / max(len(frames), 1), 1)}
    for k, v in errs.items():
        a = np.concatenate(v) if v else np.zeros(0)
        res[k] = {"pixels": int(a.size), "abs_rel_mean": float(a.mean()) if a.size else None,
                  "abs_rel_median": float(np.median(a)) if a.size else None,
                  "within_25pct": float((a < 0.25).mean()) if a.size else None}
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("extract")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--out")
    args = ap.parse_args()
    res = probe(args.extract, args.every)
    print(json.dumps(res, indent=1))
    if args.out:
        atomic_write_text(args.out, json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
