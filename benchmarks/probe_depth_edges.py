"""Probe (issue 21): predicted depth of near (<= 10 m) object pixels by their distance to the label's edge.

    .venv/bin/python benchmarks/probe_depth_edges.py VIEW [--every 2] [--near-m 10] --json OUT.json

VIEW: an extract (or a view of symlinks) with ``depth_pred/`` (``skyeye predict-depth``), ``depth_gt/`` and
``fv_semantic/``. For every near pixel of each class with depth GT: its distance in full-resolution pixels to the
nearest pixel of another label (``cv2.distanceTransform`` of the class mask), then per distance bin the pixel
share, abs rel, median log ratio (> 0 = predicted too far) and the share more than 50 % off. Thin objects whose
edge pixels take the background's depth show a high abs rel in the first bins. Run it on tuning towns only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from skyeye_core.classes import FV_CLASSES  # noqa: E402
from skyeye_core.data.extract import Extract  # noqa: E402

CLASSES = ("vegetation", "person", "two_wheeler", "car", "truck")
BINS = ((0.0, 1.5), (1.5, 3.0), (3.0, 6.0), (6.0, float("inf")))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("view")
    p.add_argument("--every", type=int, default=2)
    p.add_argument("--near-m", type=float, default=10.0)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    ex = Extract(a.view)
    t0 = time.time()
    rows: dict[str, list[np.ndarray]] = {c: [] for c in CLASSES}
    for f in ex.frames[:: a.every]:
        sem, gt, pred = ex.fv_semantic(f.index), ex.depth_gt(f.index), ex.depth_pred(f.index)
        if sem is None or gt is None or pred is None:
            continue
        pred = pred.astype(np.float32)
        for c in CLASSES:
            m = sem == FV_CLASSES.index(c)
            sel = m & (gt > 0.001) & (gt <= a.near_m) & (pred > 0)
            if not sel.any():
                continue
            dist = cv2.distanceTransform(m.astype(np.uint8), cv2.DIST_L2, 3)
            rows[c].append(np.stack([dist[sel], np.abs(pred[sel] - gt[sel]) / gt[sel], np.log(pred[sel] / gt[sel])], 1))
    out = {"view": a.view, "every": a.every, "near_m": a.near_m, "wall_s": round(time.time() - t0, 1),
           "load_average": os.getloadavg(), "machine": platform.processor() or platform.machine(), "classes": {}}
    for c, parts in rows.items():
        if not parts:
            out["classes"][c] = {"pixels": 0}
            continue
        x = np.concatenate(parts)
        entry = {"pixels": int(len(x)), "abs_rel": round(float(x[:, 1].mean()), 4), "bins": []}
        for lo, hi in BINS:
            s = (x[:, 0] > lo) & (x[:, 0] <= hi)
            if s.any():
                entry["bins"].append({"edge_px": [lo, hi if np.isfinite(hi) else None],
                                      "share": round(float(s.mean()), 4), "abs_rel": round(float(x[s, 1].mean()), 4),
                                      "median_log_ratio": round(float(np.median(x[s, 2])), 4),
                                      "share_over_0.5": round(float((x[s, 1] > 0.5).mean()), 4)})
        out["classes"][c] = entry
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        Path(a.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
