"""Standard depth metrics (Eigen et al.; Monodepth2's evaluation), metric: no median scaling."""

from __future__ import annotations

import numpy as np

__all__ = ["METRIC_NAMES", "depth_metrics"]

METRIC_NAMES = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")


def depth_metrics(pred_m: np.ndarray, gt_m: np.ndarray, min_depth_m: float = 1e-3, max_depth_m: float = 80.0,
                  mask: np.ndarray | None = None) -> dict | None:
    """Metrics of one image over pixels with ``min_depth_m < gt <= max_depth_m`` (and ``mask``).

    ``pred_m`` is clipped to the same range (as Monodepth2 does). ``mask`` (H, W) bool restricts
    the pixels further (e.g. a distance band) without changing the clipping. Returns None when
    no pixel is valid; else ``abs_rel, sq_rel, rmse, rmse_log, a1 (delta < 1.25), a2 (1.25^2),
    a3 (1.25^3)`` and ``pixels``.
    """
    gt = np.asarray(gt_m, dtype=np.float64)
    pred = np.asarray(pred_m, dtype=np.float64)
    if pred.shape != gt.shape:
        raise ValueError(f"depth_metrics: prediction {pred.shape} and GT {gt.shape} differ in shape")
    valid = np.isfinite(gt) & (gt > min_depth_m) & (gt <= max_depth_m)
    mask = valid if mask is None else valid & np.asarray(mask, dtype=bool)
    if not mask.any():
        return None
    g = gt[mask]
    p = np.clip(np.nan_to_num(pred[mask], nan=max_depth_m, posinf=max_depth_m), min_depth_m, max_depth_m)
    ratio = np.maximum(g / p, p / g)
    return {
        "abs_rel": float(np.mean(np.abs(g - p) / g)),
        "sq_rel": float(np.mean((g - p) ** 2 / g)),
        "rmse": float(np.sqrt(np.mean((g - p) ** 2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(g) - np.log(p)) ** 2))),
        "a1": float(np.mean(ratio < 1.25)),
        "a2": float(np.mean(ratio < 1.25 ** 2)),
        "a3": float(np.mean(ratio < 1.25 ** 3)),
        "pixels": int(mask.sum()),
    }
