"""BEV semantic metrics over a whole split (DESIGN.md section 7, skyeye-reference.md section 6).

One confusion matrix (rows = GT, columns = prediction) summed over every frame, on the cells whose GT is known
(GT 255 never counts). A model cell that predicts nothing (255, or any id outside the 8 classes) on a GT-known cell
counts as a miss of the GT class (a false negative). IoU_c = TP / (TP + FP + FN); mIoU = the plain mean over all
8 BEV classes (a class with no GT cells scores 0 and is reported as absent); ``miou_present`` averages the classes
present in the GT only. IoU values are in percent.

Used by ``skyeye evaluate``, replay, fusion and the benchmarks, so every number in the project is the same metric.
"""

from __future__ import annotations

import numpy as np

from ..classes import BEV_CLASSES
from .confusion import ConfusionMeter
from .paper import PAPER_TABLE1

__all__ = ["BevMetrics", "table1_markdown"]


class BevMetrics:
    """Accumulates one BEV confusion matrix over many frames.

    Args:
        num_classes: number of BEV classes (8; names from :data:`skyeye_core.classes.BEV_CLASSES` when 8).
    """

    def __init__(self, num_classes: int = len(BEV_CLASSES)):
        self.num_classes = int(num_classes)
        self.names = BEV_CLASSES if self.num_classes == len(BEV_CLASSES) else tuple(str(i) for i in range(self.num_classes))
        self.meter = ConfusionMeter(self.num_classes, unknown_pred_is_error=True)
        self.frames = 0

    def update(self, pred_zx: np.ndarray, gt_zx: np.ndarray, valid: np.ndarray | None = None) -> None:
        """Add one frame.

        Args:
            pred_zx: (Z, X) uint8 predicted class ids; 255 (or any id >= C) = no prediction (a miss).
            gt_zx: (Z, X) uint8 GT class ids; 255 = unknown (not counted).
            valid: optional (Z, X) bool; cells outside it are not counted either.
        Raises:
            ValueError: the shapes differ.
        """
        pred = np.asarray(pred_zx)
        gt = np.asarray(gt_zx)
        if pred.shape != gt.shape or pred.ndim != 2:
            raise ValueError(f"BevMetrics.update: prediction {pred.shape} and GT {gt.shape} must be the same (Z, X) shape")
        if valid is not None and np.shape(valid) != gt.shape:
            raise ValueError(f"BevMetrics.update: valid mask {np.shape(valid)} differs from GT {gt.shape}")
        self.meter.update(gt, pred, valid)
        self.frames += 1

    def merge(self, other: BevMetrics) -> BevMetrics:
        """Add another accumulator's counts (e.g. from another process)."""
        self.meter.merge(other.meter)
        self.frames += other.frames
        return self

    @property
    def confusion(self) -> np.ndarray:
        """(C, C) int64 counts, rows = GT, columns = prediction (no-prediction cells are in ``missed``)."""
        return self.meter.cm

    def result(self) -> dict:
        """JSON-ready summary.

        Returns:
            ``{"miou", "miou_present", "per_class": {name: IoU %}, "present": {name: bool}, "frames", "cells",
            "coverage", "gt_cells": {name: int}, "confusion": [[int]] (GT rows x predicted columns),
            "missed": [int] (GT cells with no prediction, per GT class)}``.
        """
        iou = self.meter.iou() * 100.0
        gt_cells = self.meter.cm.sum(axis=1) + self.meter.missed
        present = gt_cells > 0
        return {
            "miou": round(float(iou.mean()), 3),
            "miou_present": round(float(iou[present].mean()), 3) if present.any() else 0.0,
            "per_class": {n: round(float(v), 3) for n, v in zip(self.names, iou)},
            "present": {n: bool(p) for n, p in zip(self.names, present)},
            "frames": int(self.frames),
            "cells": int(gt_cells.sum()),
            "coverage": round(self.meter.coverage(), 5),
            "gt_cells": {n: int(v) for n, v in zip(self.names, gt_cells)},
            "confusion": self.meter.cm.tolist(),
            "missed": self.meter.missed.tolist(),
        }


_SHORT = {"road": "Road", "sidewalk": "Sidew.", "building": "Build.", "terrain": "Terrain", "person": "Person",
          "two_wheeler": "2-Wh.", "car": "Car", "truck": "Truck"}


def _fmt(v: float) -> str:
    return f"{v:.2f}"


def table1_markdown(rows: dict[str, dict], include_paper: bool = True, title: str | None = None) -> str:
    """A Markdown table in the layout of the paper's Table 1.

    Args:
        rows: method name -> :meth:`BevMetrics.result` dict; an optional key ``"bev_gt"`` (bool) fills the GT? column
            (whether BEV ground truth was used for training; blank when missing).
        include_paper: append the paper's KITTI-360 rows (a different dataset: for the layout and orders of magnitude,
            not for a like-for-like comparison).
        title: optional first line.
    Returns:
        The table; a class absent from the GT of a row shows "absent" (it still counts as 0 in that row's mIoU), and a
        column "mIoU (present)" gives the mean over present classes.
    """
    names = BEV_CLASSES
    head = ["Method", "GT?"] + [_SHORT.get(n, n) for n in names] + ["mIoU", "mIoU (present)", "frames"]
    lines = [f"**{title}**", ""] if title else []
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join(["---"] * len(head)) + "|")
    any_absent = False
    for method, r in rows.items():
        gt = r.get("bev_gt")
        gt_s = "" if gt is None else ("yes" if gt else "no")
        cells = []
        for n in names:
            if not r.get("present", {}).get(n, True):
                cells.append("absent")
                any_absent = True
            else:
                cells.append(_fmt(r["per_class"][n]))
        lines.append("| " + " | ".join([method, gt_s] + cells + [_fmt(r["miou"]), _fmt(r.get("miou_present", r["miou"])),
                                                                  str(r.get("frames", ""))]) + " |")
    if include_paper:
        for method, (uses_gt, iou, miou) in PAPER_TABLE1.items():
            lines.append("| " + " | ".join([f"paper: {method} (KITTI-360)", "yes" if uses_gt else "no"]
                                           + [_fmt(v) for v in iou] + [_fmt(miou), "", ""]) + " |")
    notes = ["IoU in percent over one confusion matrix of the whole split, on cells with known BEV GT; "
             "cells a model leaves without a class count as misses; mIoU = mean over all 8 classes."]
    if any_absent:
        notes.append("'absent': the class has no GT cell in the split (IoU 0 in mIoU, excluded from mIoU (present)).")
    if include_paper:
        notes.append("Rows 'paper: ...' are the published KITTI-360 numbers (another dataset), shown for the layout only.")
    return "\n".join(lines + [""] + notes) + "\n"
