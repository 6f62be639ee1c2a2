"""What an extract's BEV ground truth holds per class: cells and frames with the class (issue 18's class balance).

Usage: ``python benchmarks/class_balance.py NAME=EXTRACT_DIR [NAME=EXTRACT_DIR ...] --out FILE.json``
(e.g. ``train=/work/data/ex/train train_more=/work/data/ex/train_more val=/work/data/ex/val``). Reads the
``bev_gt/`` of each extract through ``skyeye_core.data.Extract`` (uint8 class ids, 255 = unknown) and writes, per name, ``frames``, ``cells``
per class and ``frames_with`` per class (frames holding at least one cell of it). Light: one core, I/O bound.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from skyeye_core.atomic import atomic_write_text  # noqa: E402
from skyeye_core.classes import BEV_CLASSES  # noqa: E402
from skyeye_core.data import Extract  # noqa: E402


def balance(extract: Path) -> dict:
    """Per-class cell counts and frames-with counts of the extract's ``bev_gt/`` (read by :class:`Extract`)."""
    ex = Extract(extract)
    C = len(BEV_CLASSES)
    cells = np.zeros(C, np.int64)
    frames_with = np.zeros(C, np.int64)
    frames = 0
    for i in range(len(ex)):
        gt = ex.bev_gt(i)
        if gt is None:
            continue
        h = np.bincount(gt.reshape(-1), minlength=256)[:C]
        cells += h
        frames_with += h > 0
        frames += 1
    if frames == 0:
        raise SystemExit(f"class_balance: {extract}/bev_gt: no BEV ground truth (expected an extract with bev_gt/)")
    names = list(BEV_CLASSES)
    return {"frames": frames, "cells": dict(zip(names, cells.tolist())),
            "frames_with": dict(zip(names, frames_with.tolist()))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("extracts", nargs="+", metavar="NAME=DIR")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args(argv)
    result = {}
    for item in args.extracts:
        name, sep, path = item.partition("=")
        if not sep:
            ap.error(f"{item}: expected NAME=EXTRACT_DIR")
        result[name] = balance(Path(path))
        print(name, result[name]["frames"], "frames; frames with:", result[name]["frames_with"])
    atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
