"""Probe (issue 21): how much of the vertical-class pixels without own geometric depth the depth carried from
earlier frames reaches, and how accurate it is (against depth GT, only for this report).

    .venv/bin/python benchmarks/probe_propagated_depth.py /work/data/ex/val --every 5 --json OUT.json

Per frame t (every ``--every``-th with all ``--offsets`` in its scene): the geometric depth of frames t+o
(:func:`skyeye_core.depth.geometric.geometric_depth`), carried into t (:mod:`skyeye_core.depth.propagate`), scored
on the pixels of building / vegetation / car / truck with GT depth in (0, 50] m, split into those that have their
own geometric depth (``own``) and those that do not (``none``), overall and within 10 m.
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
from skyeye_core.depth.geometric import geometric_depth  # noqa: E402
from skyeye_core.depth.propagate import PROPAGATE_FV, carried_into  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("extract")
    p.add_argument("--every", type=int, default=5)
    p.add_argument("--offsets", default="-2,-4,-6,-8,-10")
    p.add_argument("--min-sources", type=int, default=2)
    p.add_argument("--agree-rel", type=float, default=0.1)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    offs = [int(o) for o in a.offsets.split(",")]
    ex = Extract(a.extract)
    fr = ex.frames
    geo_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def geo(i):
        if i not in geo_cache:
            lab = ex.fv_semantic(i)
            geo_cache[i] = (geometric_depth(lab, ex.K_of(i), ex.T_base_cam), lab)
        return geo_cache[i]

    stats: dict = {}
    t0 = time.time()
    n = 0
    for f in fr[:: a.every]:
        idx = [f.index + o for o in offs]
        if any(j < 0 or j >= len(fr) or fr[j].scene != f.scene for j in idx):
            continue
        g_t, lab_t = geo(f.index)
        gt = ex.depth_gt(f.index)
        prop = carried_into(ex, f.index, geo, tuple(offs), a.min_sources, a.agree_rel)
        n += 1
        for c in PROPAGATE_FV:
            base = (lab_t == c) & (gt > 0) & (gt <= 50)
            for near in (False, True):
                m = base & (gt <= 10) if near else base
                for own in (True, False):
                    sel = m & ((g_t > 0) if own else (g_t == 0))
                    key = f"{FV_CLASSES[c]}{'_le10m' if near else ''}_{'own' if own else 'none'}"
                    s = stats.setdefault(key, {"pixels": 0, "covered": 0, "abs_rel_sum": 0.0, "delta1": 0})
                    s["pixels"] += int(sel.sum())
                    hit = sel & (prop > 0)
                    s["covered"] += int(hit.sum())
                    if hit.any():
                        r = np.abs(prop[hit] - gt[hit]) / gt[hit]
                        s["abs_rel_sum"] += float(r.sum())
                        s["delta1"] += int((np.maximum(prop[hit] / gt[hit], gt[hit] / prop[hit]) < 1.25).sum())
        for j in list(geo_cache):
            if j < f.index + min(offs):
                del geo_cache[j]
    out = {"extract": a.extract, "frames": n, "offsets": offs, "min_sources": a.min_sources, "agree_rel": a.agree_rel,
           "wall_s": round(time.time() - t0, 1), "load_average": os.getloadavg(), "machine": platform.processor() or platform.machine(),
           "classes": {}}
    for k, s in stats.items():
        out["classes"][k] = {"pixels": s["pixels"], "coverage": round(s["covered"] / max(s["pixels"], 1), 4),
                             "abs_rel": round(s["abs_rel_sum"] / s["covered"], 4) if s["covered"] else None,
                             "delta1": round(s["delta1"] / s["covered"], 4) if s["covered"] else None}
    for k, s in out["classes"].items():
        print(f"{k:28s} px {s['pixels']:9d} cover {s['coverage']:.3f} abs_rel {s['abs_rel']} d1 {s['delta1']}")
    print(f"{n} frames, {out['wall_s']} s, load {os.getloadavg()[0]:.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
