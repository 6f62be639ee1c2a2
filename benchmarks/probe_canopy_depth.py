"""Probe (issue 21): what the stixel depth gives tree crowns, with and without ``canopy_height_m``, and how tight
the crown's upper bound is (against depth GT, only for this report; never run it on the held-out towns to tune).

    .venv/bin/python benchmarks/probe_canopy_depth.py /work/data/ex/val --every 4 [--pred] --json OUT.json

Vegetation pixels with GT depth in (0, 50] m of every ``--every``-th frame, split by the height of their GT point
above the road (< 1.5 m: hedges, trunks; 1.5-3 m; >= 3 m: crowns): coverage and accuracy of
:func:`skyeye_core.depth.geometric.geometric_depth` plain and capped at ``--canopy-height`` m; for the crown pixels
the cap removes, how often the uncapped depth is below GT (the bound ``d <= 1.1 x stixel`` violated). ``--pred``
also scores the extract's ``depth_pred/`` on the same bands (median log ratio: > 0 = predicted too far).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from skyeye_core.classes import FV_CLASSES  # noqa: E402
from skyeye_core.data.extract import Extract  # noqa: E402
from skyeye_core.depth.geometric import GeometricDepthConfig, geometric_depth  # noqa: E402

VEG = FV_CLASSES.index("vegetation")
BANDS = (("below_1.5m", 0.0, 1.5), ("1.5-3m", 1.5, 3.0), ("above_3m", 3.0, np.inf))


def _score(d: np.ndarray, gt: np.ndarray) -> dict:
    ok = d > 0
    if not ok.any():
        return {"coverage": 0.0, "abs_rel": None, "median_log_ratio": None}
    r = d[ok] / gt[ok]
    return {"coverage": round(float(ok.mean()), 4), "abs_rel": round(float(np.mean(np.abs(r - 1))), 4),
            "median_log_ratio": round(float(np.median(np.log(r))), 4)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("extract")
    p.add_argument("--every", type=int, default=4)
    p.add_argument("--canopy-height", type=float, default=2.0)
    p.add_argument("--pred", action="store_true", help="also score depth_pred/ (skyeye predict-depth)")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    ex = Extract(a.extract)
    capped_cfg = GeometricDepthConfig(canopy_height_m=a.canopy_height)
    cols: dict[str, list] = {k: [] for k in ("gt", "height", "plain", "capped", "pred")}
    t0 = time.time()
    for f in ex.frames[:: a.every]:
        i = f.index
        gt, lab = ex.depth_gt(i), ex.fv_semantic(i)
        m = (lab == VEG) & (gt > 0) & (gt <= 50)
        v, u = np.nonzero(m)
        K, T = ex.K_of(i), ex.T_base_cam
        z = gt[m]
        P = T[:3, :3] @ np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z]) + T[:3, 3:4]
        cols["gt"].append(z)
        cols["height"].append(P[2])
        cols["plain"].append(geometric_depth(lab, K, T)[m])
        cols["capped"].append(geometric_depth(lab, K, T, capped_cfg)[m])
        if a.pred:
            cols["pred"].append(np.load(Path(a.extract) / "depth_pred" / f"{i:06d}.npy").astype(np.float32)[m])
    c = {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}
    out = {"extract": a.extract, "every": a.every, "canopy_height_m": a.canopy_height, "pixels": int(c["gt"].size),
           "wall_s": round(time.time() - t0, 1), "load_average": os.getloadavg(),
           "machine": platform.processor() or platform.machine(), "bands": {}}
    for name, lo, hi in BANDS:
        sel = (c["height"] >= lo) & (c["height"] < hi)
        row = {"pixels": int(sel.sum()), "plain": _score(c["plain"][sel], c["gt"][sel]),
               "capped": _score(c["capped"][sel], c["gt"][sel])}
        if a.pred:
            row["pred"] = _score(c["pred"][sel], c["gt"][sel])
        out["bands"][name] = row
    crown = (c["capped"] == 0) & (c["plain"] > 0)
    b, z = c["plain"][crown], c["gt"][crown]
    out["crown_bound"] = {"pixels": int(crown.sum()), "share_of_vegetation": round(float(crown.mean()), 4) if crown.size else 0.0,
                          "violated_1.1": round(float(np.mean(z > 1.1 * b)), 4) if b.size else None,
                          "median_bound_over_gt": round(float(np.median(b / z)), 4) if b.size else None}
    print(json.dumps(out, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
