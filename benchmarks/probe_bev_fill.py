"""Probe (issue 21): BEV-level fusion of two pseudolabel runs of one extract: the first run's label wherever it has
one, the second run's label (only for some classes) in the cells the first left unknown. Scored against bev_gt/
like ``report.json`` (IoU over cells both know, coverage of GT-known cells); run it on tuning towns only.

    .venv/bin/python benchmarks/probe_bev_fill.py EXTRACT FIRST_DIR SECOND_DIR --json OUT.json

``FIRST_DIR`` / ``SECOND_DIR`` are ``skyeye pseudolabel --out`` directories (``NNNNNN.png`` per target frame, picture
view). Rows: the first alone, the second alone, and the fill with each allowlist of ``--fill-sets`` (comma-separated
BEV class names per set, ``;`` between sets; ``all`` = every class).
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
from skyeye_core.classes import BEV_CLASSES, IGNORE_ID  # noqa: E402
from skyeye_core.data.extract import Extract  # noqa: E402
from skyeye_core.data.files import read_label_png  # noqa: E402
from skyeye_core.evaluate.confusion import ConfusionMeter  # noqa: E402
from skyeye_core.geometry import picture_to_tensor  # noqa: E402

DEFAULT_SETS = "all;road,sidewalk,terrain;building;road,sidewalk,terrain,building;car,truck;building,car,truck"


def fill_unknown(first_zx: np.ndarray, second_zx: np.ndarray, classes: tuple[int, ...]) -> np.ndarray:
    """(Z, X) uint8: ``first_zx`` wherever it has a label; in its unknown (255) cells ``second_zx``'s label when that
    label is one of ``classes`` (BEV ids), else 255."""
    lut = np.zeros(256, bool)
    lut[list(classes)] = True
    return np.where((first_zx == IGNORE_ID) & lut[second_zx], second_zx, first_zx).astype(np.uint8)


def _summary(m: ConfusionMeter) -> dict:
    d = m.to_dict(BEV_CLASSES)
    return {k: d[k] for k in ("miou", "iou", "coverage", "class_coverage")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("extract")
    p.add_argument("first")
    p.add_argument("second")
    p.add_argument("--fill-sets", default=DEFAULT_SETS)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    t0 = time.time()
    ex = Extract(a.extract)
    sets = [tuple(BEV_CLASSES) if s.strip() == "all" else tuple(c.strip() for c in s.split(",")) for s in a.fill_sets.split(";")]
    for s in sets:
        bad = [c for c in s if c not in BEV_CLASSES]
        if bad:
            raise SystemExit(f"--fill-sets: {bad[0]!r} is not a BEV class; expected some of {list(BEV_CLASSES)}")
    n = len(BEV_CLASSES)
    meters = {"first": ConfusionMeter(n), "second": ConfusionMeter(n)}
    meters.update({"fill:" + "+".join(s): ConfusionMeter(n) for s in sets})
    frames = 0
    for png in sorted(Path(a.first).glob("[0-9]*.png")):
        other = Path(a.second) / png.name
        gt = ex.bev_gt(int(png.stem))
        if gt is None or not other.exists():
            continue
        one, two = (picture_to_tensor(read_label_png(f)) for f in (png, other))
        valid = gt != IGNORE_ID
        meters["first"].update(gt, one, valid)
        meters["second"].update(gt, two, valid)
        for s in sets:
            ids = tuple(BEV_CLASSES.index(c) for c in s)
            meters["fill:" + "+".join(s)].update(gt, fill_unknown(one, two, ids), valid)
        frames += 1
    if not frames:
        raise SystemExit(f"{a.first}: no pseudolabel PNG with a matching one in {a.second} and bev_gt/ in {a.extract}")
    out = {"extract": a.extract, "first": a.first, "second": a.second, "frames": frames,
           "rows": {k: _summary(m) for k, m in meters.items()}, "wall_s": round(time.time() - t0, 1),
           "load_average": [round(x, 2) for x in os.getloadavg()], "machine": platform.machine()}
    for k, r in out["rows"].items():
        print(f"{k:45s} mIoU {r['miou']:6.2f} cov {r['coverage']:.3f} "
              + " ".join(f"{c[:5]} {v:5.1f}" for c, v in r["iou"].items()))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
