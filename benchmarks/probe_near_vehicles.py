"""Probe (issue 21): how predicted depth (``depth_pred/``) errs on near vehicles, against depth GT.

On every n-th frame, car (and truck) pixels with GT depth <= ``--near`` metres: the ratio prediction / GT (median,
10th / 90th percentile, share beyond 1.25x and below 0.8x), their median image row (as a fraction of the height),
the share with a stixel depth (``geometric_depth``) and its abs rel, and the share with a bottom-edge bound
(``bottom_edge_bound``, the depth loss's hinge classes), how the prediction sits against that bound
(prediction / bound median, share beyond bound x 1.1) and how far inside it the GT lies. Labels, GT and the stored
predictions only: no network runs. Usage::

    python benchmarks/probe_near_vehicles.py EXTRACT [--every 10] [--near 10] [--out OUT.json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from skyeye_core.atomic import atomic_write_text
from skyeye_core.classes import FV_CLASSES
from skyeye_core.data.extract import Extract
from skyeye_core.depth.config import LossConfig
from skyeye_core.depth.geometric import bottom_edge_bound, geometric_depth

# the classes the depth training puts under the bottom-edge hinge (one owner: the loss config)
EDGE_CLASSES = tuple(FV_CLASSES.index(c) for c in LossConfig().edge_hinge_classes)


def probe(extract: str, classes=("car", "truck"), every: int = 10, near_m: float = 10.0) -> dict:
    ex = Extract(extract)
    out: dict = {"extract": str(extract), "every": every, "near_m": near_m, "classes": {}}
    frames = [f.index for f in ex.frames[::every]]
    for name in classes:
        c = FV_CLASSES.index(name)
        ratio, rows, geo_err, pb, gb = [], [], [], [], []
        n = n_geo = n_bound = 0
        for i in frames:
            lab, gt, pred = ex.fv_semantic(i), ex.depth_gt(i), ex.depth_pred(i)
            if lab is None or gt is None or pred is None:
                continue
            m = (lab == c) & (gt > 0) & (gt <= near_m)
            if not m.any():
                continue
            K = ex.K_of(i)
            geo = geometric_depth(lab, K, ex.T_base_cam)
            bound = bottom_edge_bound(lab, K, ex.T_base_cam, EDGE_CLASSES)
            n += int(m.sum())
            ratio.append(pred[m] / gt[m])
            rows.append(np.nonzero(m)[0] / m.shape[0])
            mg = m & (geo > 0)
            n_geo += int(mg.sum())
            geo_err.append(np.abs(geo[mg] - gt[mg]) / gt[mg])
            mb = m & (bound > 0)
            n_bound += int(mb.sum())
            pb.append(pred[mb] / bound[mb])
            gb.append(gt[mb] / bound[mb])
        if not n:
            out["classes"][name] = {"pixels": 0}
            continue
        r, g, p_b, g_b = (np.concatenate(a) for a in (ratio, geo_err, pb, gb))
        out["classes"][name] = {
            "pixels": n,
            "pred_over_gt": {"median": float(np.median(r)), "p10": float(np.percentile(r, 10)),
                             "p90": float(np.percentile(r, 90)), "beyond_1.25x": float((r > 1.25).mean()),
                             "below_0.8x": float((r < 0.8).mean())},
            "median_row_fraction": float(np.median(np.concatenate(rows))),
            "stixel_share": n_geo / n, "stixel_abs_rel": float(g.mean()) if g.size else None,
            "bound_share": n_bound / n,
            "pred_over_bound_median": float(np.median(p_b)) if p_b.size else None,
            "pred_beyond_bound_x1.1": float((p_b > 1.1).mean()) if p_b.size else None,
            "gt_over_bound_median": float(np.median(g_b)) if g_b.size else None,
        }
    src = ex.root / "depth_pred" / "_source.json"
    if src.is_file():
        out["prediction_source"] = json.loads(src.read_text())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("extract")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--near", type=float, default=10.0)
    ap.add_argument("--out")
    args = ap.parse_args()
    if args.every < 1 or not args.near > 0:
        ap.error("expected --every >= 1 and --near > 0")
    res = probe(args.extract, every=args.every, near_m=args.near)
    print(json.dumps(res, indent=1))
    if args.out:
        atomic_write_text(args.out, json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
