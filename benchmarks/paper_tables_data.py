"""Data steps of ``benchmarks/paper_tables.py``: split summaries, the no-GT view of the train extract, pseudolabels."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from _common import skyeye  # benchmarks/ is on sys.path (run as a script)

VIEW_LINKS = ("rgb", "fv_semantic")  # what the no-GT view shares with the original extract
VIEW_COPIES = ("manifest.json", "frames.jsonl", "windows.json")


def split_info(dirs: list[str]) -> dict:
    """Frames, scenes and town seeds (from the bag names) of extracts."""
    from skyeye_core.data.extract import Extract

    out = {"dirs": dirs, "frames": 0, "labelled": 0, "bev_gt": 0, "scenes": [], "bags": []}
    for d in dirs:
        ex = Extract(d)
        out["frames"] += len(ex)
        out["labelled"] += sum(f.labelled for f in ex.frames)
        out["bev_gt"] += sum(bool(f.has.get("bev_gt")) for f in ex.frames)
        out["scenes"].append([sum(f.scene == s for f in ex.frames) for s in sorted({f.scene for f in ex.frames})])
        out["bags"] += [Path(b).name for b in ex.manifest.get("source", {}).get("bags", [])]
    out["town_seeds"] = [int(m.group(1)) for b in out["bags"] if (m := re.search(r"(\d+)$", b))]
    return out


def labelled_per_scene(dirs: list[str]) -> list[int]:
    from skyeye_core.data.extract import Extract

    counts = []
    for d in dirs:
        ex = Extract(d)
        for s in sorted({f.scene for f in ex.frames}):
            counts.append(sum(1 for f in ex.frames if f.scene == s and f.labelled))
    return counts


def make_nogt_view(src: Path, dst: Path) -> Path:
    """A copy of extract ``src`` without bev_gt/ and depth_gt/ (rgb/ and fv_semantic/ are symlinks)."""
    if (dst / "manifest.json").is_file():
        return dst
    tmp = dst.with_name(dst.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in VIEW_LINKS:
        if (src / name).exists():
            os.symlink((src / name).resolve(), tmp / name)
    for name in VIEW_COPIES:
        shutil.copy2(src / name, tmp / name)
    os.replace(tmp, dst)
    return dst


def make_pseudolabels(a, views: list[Path], gt_dirs: list[str]) -> dict:
    """``skyeye pseudolabel`` on every no-GT view (resumes), then their quality against the BEV GT (report only)."""
    from skyeye_core.data.extract import Extract
    from skyeye_core.evaluate import BevMetrics
    from skyeye_core.evaluate.confusion import iou_from_confusion

    info = {"depth": a.plabel_depth, "depth_checkpoint": a.depth_checkpoint, "commands": [], "wall_s": 0.0}
    for v in views:
        if a.plabel_depth != "geometric":
            args = ["predict-depth", str(v), "--checkpoint", a.depth_checkpoint, "--threads", str(a.threads), "--no-progress"]
            info["commands"].append("skyeye " + " ".join(args))
            info["wall_s"] += skyeye(*args)
        args = ["pseudolabel", str(v), "--depth", a.plabel_depth, "--workers", str(a.workers), "--quiet"]
        info["commands"].append("skyeye " + " ".join(args))
        info["wall_s"] += skyeye(*args)
    m = BevMetrics()
    for v, g in zip(views, gt_dirs):
        exv, exg = Extract(v), Extract(g)
        for f in exg.frames:
            pl, gt = exv.pseudolabel(f.index), exg.bev_gt(f.index)
            if pl is not None and gt is not None:
                m.update(pl, gt)
    r = m.result()
    on_labelled = iou_from_confusion(m.confusion) * 100
    info["quality_vs_gt"] = {"frames": r["frames"], "coverage": r["coverage"],
                             "miou_on_labelled_cells": round(float(on_labelled.mean()), 3),
                             "per_class_on_labelled_cells": {n: round(float(x), 3) for n, x in zip(r["per_class"], on_labelled)},
                             "miou_misses_counted": r["miou"]}
    return info
