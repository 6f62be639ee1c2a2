"""Probe (issue 21): what supervision the near (<= 10 m) pixels of each FV class get in depth training, and how
the trained network does on each kind (against depth GT, only for this report; run it on tuning towns only).

    .venv/bin/python benchmarks/probe_near_depth.py /work/data/ex/val [--checkpoint CKPT] [--every 2] --json OUT.json

The training targets are rebuilt exactly as ``skyeye train-depth`` builds them from the checkpoint's profile
(:meth:`skyeye_core.depth.dataset.DepthSamples.from_extracts` at the network size: stixel / carried geometric
depth, bottom-edge and crown upper bounds). Each near pixel with GT falls in one group: ``target`` (geometric
depth), ``bound`` (only an upper bound), ``band`` (car roofs: between their stixel depth and ``1 + roof_band_rel``
times it), ``photometric`` (none of these: only the photometric term and smoothness). Per class and group: pixel
share, the target's abs rel (how right the supervision is), the prediction's abs rel and median log ratio (> 0 =
predicted too far), for ``bound`` how often the bound itself is below GT, for ``band`` how often GT lies in it.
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
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from skyeye_core.classes import FV_CLASSES  # noqa: E402
from skyeye_core.data.extract import Extract  # noqa: E402
from skyeye_core.depth.checkpoint import load_depth_model  # noqa: E402
from skyeye_core.depth.dataset import DepthSamples  # noqa: E402
from skyeye_core.depth.predict import default_checkpoint  # noqa: E402

CLASSES = ("building", "vegetation", "person", "two_wheeler", "car", "truck")


def _rel(d: np.ndarray, gt: np.ndarray) -> dict:
    if not d.size:
        return {"abs_rel": None, "median_log_ratio": None}
    r = d / gt
    return {"abs_rel": round(float(np.mean(np.abs(r - 1))), 4), "median_log_ratio": round(float(np.median(np.log(r))), 4)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("extract")
    p.add_argument("--checkpoint", default=str(default_checkpoint()))
    p.add_argument("--every", type=int, default=2, help="score every N-th sample")
    p.add_argument("--near-m", type=float, default=10.0)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    t0 = time.time()
    net, cfg, _ = load_depth_model(a.checkpoint)
    net.eval()
    lc = cfg.loss
    edge = tuple(FV_CLASSES.index(c) for c in lc.edge_hinge_classes) if lc.edge_hinge_weight > 0 else None
    prop = ((lc.ground_propagate_offsets, lc.ground_propagate_min_sources, lc.ground_propagate_agree_rel)
            if lc.ground_propagate_offsets else None)
    s = DepthSamples.from_extracts([a.extract], cfg.image_wh, lc.source_offsets, labels=True, geometric=lc.ground_classes,
                                   edge_classes=edge, propagate=prop, canopy_height_m=lc.ground_canopy_height_m,
                                   roof_height_m=lc.ground_roof_height_m,
                                   overhang_m=lc.ground_overhang_m)
    ex = Extract(a.extract)
    W, H = cfg.image_wh
    acc: dict[str, dict[str, list]] = {c: {k: [] for k in ("gt", "pred", "geo", "edge")} for c in CLASSES}
    with torch.no_grad():
        for m in range(0, len(s), a.every):
            frame = int(s.names[m].rsplit(":", 1)[1])
            gt = ex.depth_gt(frame)
            if gt is None:
                continue
            gt = cv2.resize(gt.astype(np.float32), (W, H), interpolation=cv2.INTER_NEAREST)
            x = s.images[s.targets[m]].float().unsqueeze(0) / 255.0
            pred = net.predict_depth(x, out_hw=(H, W))[0, 0].numpy()
            lab = s.labels[m].numpy()
            geo = s.geo[m, 0].float().numpy() if s.geo.dim() == 4 else s.geo[m].float().numpy()
            bnd = s.edge[m, 0].float().numpy() if s.edge.dim() == 4 else s.edge[m].float().numpy()
            near = (gt > 0) & (gt <= a.near_m)
            for c in CLASSES:
                sel = near & (lab == FV_CLASSES.index(c))
                for k, arr in (("gt", gt), ("pred", pred), ("geo", geo), ("edge", bnd)):
                    acc[c][k].append(arr[sel])
    out = {"extract": a.extract, "checkpoint": a.checkpoint, "every": a.every, "near_m": a.near_m,
           "image_wh": list(cfg.image_wh), "classes": {}}
    for c in CLASSES:
        v = {k: np.concatenate(x) if x else np.zeros(0, np.float32) for k, x in acc[c].items()}
        n = v["gt"].size
        groups = {"target": v["geo"] > 0, "bound": (v["geo"] <= 0) & (v["edge"] > 0),
                  "band": (v["geo"] <= 0) & (v["edge"] < 0)}
        groups["photometric"] = ~(groups["target"] | groups["bound"] | groups["band"])
        row = {"pixels": int(n), "pred_all": _rel(v["pred"], v["gt"])}
        for g, sel in groups.items():
            r = {"share": round(float(sel.mean()), 4) if n else 0.0, "pred": _rel(v["pred"][sel], v["gt"][sel])}
            if g == "target":
                r["target"] = _rel(v["geo"][sel], v["gt"][sel])
            if g == "band":
                lo = -v["edge"][sel]
                r["band_holds_gt"] = round(float(np.mean((lo <= v["gt"][sel]) & (v["gt"][sel] <= lo * (1 + lc.roof_band_rel)))), 4) if sel.any() else None
            if g == "bound":
                r["bound_below_gt"] = round(float(np.mean(v["edge"][sel] * (1 + lc.edge_hinge_margin) < v["gt"][sel])), 4) if sel.any() else None
                r["pred_above_bound"] = round(float(np.mean(v["pred"][sel] > v["edge"][sel] * (1 + lc.edge_hinge_margin))), 4) if sel.any() else None
            row[g] = r
        out["classes"][c] = row
    out.update(wall_s=round(time.time() - t0, 1), load_average=os.getloadavg(),
               machine=platform.processor() or platform.machine())
    print(json.dumps(out, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
