"""Probe (issue 21): the stixel depth of object pixels against depth GT, without and with the overhang rule
(``GeometricDepthConfig.overhang_m``), per class, all (0-50 m) and near (<= 10 m). Run it on tuning towns only.

    .venv/bin/python benchmarks/probe_overhang.py /work/data/ex/val_busy [--every 4] [--ratio 1.2] --json OUT.json

Scores only pixels that get a stixel depth (the rule changes depths, not which pixels have one). ``share_over_0.3``:
the share of them more than 30 % off (an overhang puts a pixel 1.4-3x too far). Also the time per frame of each
variant (one core; the load average is recorded beside it).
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

CLASSES = ("person", "two_wheeler", "car", "truck")
RULE = {"person": 0.3, "two_wheeler": 0.6, "truck": 0.3}


def _score(d: np.ndarray, gt: np.ndarray) -> dict:
    if not d.size:
        return {"pixels": 0, "abs_rel": None, "share_over_0.3": None}
    rel = np.abs(d - gt) / gt
    return {"pixels": int(d.size), "abs_rel": round(float(rel.mean()), 4),
            "share_over_0.3": round(float((rel > 0.3).mean()), 4)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("extract")
    p.add_argument("--every", type=int, default=4)
    p.add_argument("--ratio", type=float, default=GeometricDepthConfig.overhang_min_ratio)
    p.add_argument("--canopy-height", type=float, default=2.0, help="as the lite depth profile")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    ex = Extract(a.extract)
    variants = {"off": GeometricDepthConfig(canopy_height_m=a.canopy_height),
                "overhang": GeometricDepthConfig(canopy_height_m=a.canopy_height, overhang_m=RULE,
                                                 overhang_min_ratio=a.ratio)}
    acc = {(v, c, r): [] for v in variants for c in CLASSES for r in ("all", "near")}
    gts = {(v, c, r): [] for v in variants for c in CLASSES for r in ("all", "near")}
    wall = dict.fromkeys(variants, 0.0)
    frames = ex.frames[:: a.every]
    for f in frames:
        lab, gt = ex.fv_semantic(f.index), ex.depth_gt(f.index)
        if lab is None or gt is None:
            continue
        for name, cfg in variants.items():
            t0 = time.perf_counter()
            d = geometric_depth(lab, ex.K_of(f.index), ex.T_base_cam, cfg)
            wall[name] += time.perf_counter() - t0
            for c in CLASSES:
                m = (lab == FV_CLASSES.index(c)) & (gt > 0) & (gt <= 50) & (d > 0)
                for r, sel in (("all", m), ("near", m & (gt <= 10))):
                    acc[(name, c, r)].append(d[sel])
                    gts[(name, c, r)].append(gt[sel])
    out = {"extract": a.extract, "every": a.every, "frames": len(frames), "overhang_m": RULE,
           "overhang_min_ratio": a.ratio, "canopy_height_m": a.canopy_height,
           "ms_per_frame": {k: round(1000 * v / max(1, len(frames)), 2) for k, v in wall.items()},
           "load_average": os.getloadavg(), "machine": platform.processor() or platform.machine(), "classes": {}}
    for c in CLASSES:
        out["classes"][c] = {v: {r: _score(np.concatenate(acc[(v, c, r)]), np.concatenate(gts[(v, c, r)]))
                                 for r in ("all", "near")} for v in variants}
    print(json.dumps(out, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
