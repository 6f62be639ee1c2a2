"""Probe (issue 21): which objects make a class's within-10 m depth error (against depth GT; tuning towns only).

    .venv/bin/python benchmarks/probe_near_objects.py EXTRACT_DIR --class person [--near-m 10] [--top 20] --json OUT.json

Every 8-connected region of the class in each frame's FV label, restricted to its pixels with GT depth in
(0, near_m]: pixel count, median GT depth, median log ratio predicted / GT (> 0: too far), its share of the class's
summed absolute relative error (so the shares add up to 1 and the class's pooled abs rel is the sum over the
pixel count), its bounding box and whether it touches the image's bottom row or a side. Predictions are clipped to
(0.001, 50] m as in ``skyeye eval-depth --max-depth 50``. Reads ``depth_pred/``, ``depth_gt/`` and ``fv_semantic/``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from skyeye_core.atomic import atomic_write_json  # noqa: E402
from skyeye_core.classes import FV_CLASSES  # noqa: E402
from skyeye_core.data.extract import Extract  # noqa: E402


def objects(ex: Extract, cls: int, near_m: float, max_m: float = 50.0) -> list[dict]:
    """One row per connected region of ``cls`` with >= 5 near GT pixels (see the module docstring)."""
    rows = []
    for f in ex.frames:
        i = f.index
        pred, gt, lab = ex.depth_pred(i), ex.depth_gt(i), ex.fv_semantic(i)
        if pred is None or gt is None or lab is None:
            continue
        pred = np.clip(pred.astype(np.float32), 1e-3, max_m)
        n, cc, stats, _ = cv2.connectedComponentsWithStats((lab == cls).astype(np.uint8), connectivity=8)
        for k in range(1, n):
            sel = (cc == k) & (gt > 0) & (gt <= near_m)
            if int(sel.sum()) < 5:
                continue
            g, p = gt[sel].astype(np.float64), pred[sel].astype(np.float64)
            x, y, w, h = (int(v) for v in stats[k, :4])
            rows.append({"frame": i, "pixels": int(sel.sum()), "gt_median_m": round(float(np.median(g)), 2),
                         "median_log_ratio": round(float(np.median(np.log(p / g))), 3),
                         "abs_rel_sum": float(np.sum(np.abs(p - g) / g)), "box_xywh": [x, y, w, h],
                         "touches_bottom": y + h >= lab.shape[0], "touches_side": x == 0 or x + w >= lab.shape[1]})
    total = sum(r["abs_rel_sum"] for r in rows) or 1.0
    for r in rows:
        r["error_share"] = round(r.pop("abs_rel_sum") / total, 4)
    return sorted(rows, key=lambda r: -r["error_share"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("extract")
    ap.add_argument("--class", dest="cls", required=True, choices=FV_CLASSES)
    ap.add_argument("--near-m", type=float, default=10.0)
    ap.add_argument("--top", type=int, default=20, help="rows printed (the JSON has all)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    rows = objects(Extract(a.extract), FV_CLASSES.index(a.cls), a.near_m)
    px = sum(r["pixels"] for r in rows)
    print(f"{a.extract}: {len(rows)} {a.cls} objects within {a.near_m:g} m, {px} pixels")
    for r in rows[: a.top]:
        print(f"  frame {r['frame']:6d} px {r['pixels']:6d} gt {r['gt_median_m']:5.1f} m  median log ratio "
              f"{r['median_log_ratio']:+.2f}  error share {r['error_share']:.3f}  box {r['box_xywh']}"
              f"{'  bottom' if r['touches_bottom'] else ''}{'  side' if r['touches_side'] else ''}")
    if a.json:
        atomic_write_json(a.json, {"extract": str(a.extract), "class": a.cls, "near_m": a.near_m, "objects": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
