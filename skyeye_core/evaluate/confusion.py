"""Confusion matrix, per-class IoU and mIoU (skyeye-reference.md section 6).

Rows are ground truth, columns predictions. Cells whose GT is 255 (or any id outside ``[0, C)``) never count.
``IoU_c = TP / (rowsum + colsum - TP + 1e-8)``; mIoU is the plain mean over **all** C classes (a class never seen
in GT or prediction counts as 0, as in the official code).

Predictions outside ``[0, C)`` (255 = "no label", e.g. a sparse pseudolabel) are not a column: they are counted
per GT class in ``missed`` and so lower :meth:`ConfusionMeter.coverage`, but not the IoU. For a model that must
predict every cell, pass ``unknown_pred_is_error=True`` to count them as misses in the IoU instead.
"""

from __future__ import annotations

import numpy as np

__all__ = ["confusion_matrix", "iou_from_confusion", "miou_from_confusion", "ConfusionMeter"]

EPS = 1e-8


def confusion_matrix(gt: np.ndarray, pred: np.ndarray, num_classes: int, valid: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Confusion (C, C) int64 and missed (C,) int64 of one label pair.

    Args:
        gt, pred: same-shape integer label arrays (255 = unknown).
        num_classes: C.
        valid: optional bool mask of cells to consider.
    Returns:
        ``(cm, missed)``: ``cm[g, p]`` counts cells with GT g and prediction p; ``missed[g]`` counts cells with GT g
        and a prediction outside ``[0, C)``.
    """
    g = np.asarray(gt).reshape(-1).astype(np.int64)
    p = np.asarray(pred).reshape(-1).astype(np.int64)
    if g.shape != p.shape:
        raise ValueError(f"confusion_matrix: gt {np.shape(gt)} and pred {np.shape(pred)} differ")
    known = (g >= 0) & (g < num_classes)
    if valid is not None:
        known &= np.asarray(valid, dtype=bool).reshape(-1)
    pk = (p >= 0) & (p < num_classes)
    both = known & pk
    cm = np.bincount(g[both] * num_classes + p[both], minlength=num_classes * num_classes)
    missed = np.bincount(g[known & ~pk], minlength=num_classes)
    return cm.reshape(num_classes, num_classes).astype(np.int64), missed.astype(np.int64)


def iou_from_confusion(cm: np.ndarray, missed: np.ndarray | None = None) -> np.ndarray:
    """Per-class IoU (C,) in [0, 1]; ``missed`` (C,) adds false negatives when given."""
    cm = np.asarray(cm, dtype=np.float64)
    tp = np.diag(cm)
    rows = cm.sum(axis=1) + (0 if missed is None else np.asarray(missed, dtype=np.float64))
    return tp / (rows + cm.sum(axis=0) - tp + EPS)


def miou_from_confusion(cm: np.ndarray, missed: np.ndarray | None = None) -> float:
    """Plain mean IoU over all classes."""
    return float(iou_from_confusion(cm, missed).mean())


class ConfusionMeter:
    """Accumulates confusion over many label pairs (e.g. a whole validation set)."""

    def __init__(self, num_classes: int, unknown_pred_is_error: bool = False):
        self.num_classes = int(num_classes)
        self.unknown_pred_is_error = bool(unknown_pred_is_error)
        self.cm = np.zeros((self.num_classes, self.num_classes), dtype=np.int64)
        self.missed = np.zeros(self.num_classes, dtype=np.int64)

    def update(self, gt: np.ndarray, pred: np.ndarray, valid: np.ndarray | None = None) -> ConfusionMeter:
        cm, missed = confusion_matrix(gt, pred, self.num_classes, valid)
        self.cm += cm
        self.missed += missed
        return self

    def merge(self, other: ConfusionMeter) -> ConfusionMeter:
        self.cm += other.cm
        self.missed += other.missed
        return self

    def iou(self) -> np.ndarray:
        """Per-class IoU (C,) in [0, 1]."""
        return iou_from_confusion(self.cm, self.missed if self.unknown_pred_is_error else None)

    def miou(self) -> float:
        return float(self.iou().mean())

    def coverage(self) -> float:
        """Fraction of GT-known cells that got a prediction in ``[0, C)``."""
        known = self.cm.sum() + self.missed.sum()
        return float(self.cm.sum() / known) if known else 0.0

    def class_coverage(self) -> np.ndarray:
        """Per GT class fraction of its cells that got a prediction (C,)."""
        known = self.cm.sum(axis=1) + self.missed
        return np.where(known > 0, self.cm.sum(axis=1) / np.maximum(known, 1), 0.0)

    def to_dict(self, class_names: tuple[str, ...] | None = None) -> dict:
        """JSON-ready summary: IoU per class (percent), mIoU (all classes, the paper's metric), ``miou_present``
        (classes with GT cells only: a short drive may have no truck), coverage, raw matrix."""
        names = class_names or tuple(str(i) for i in range(self.num_classes))
        iou = self.iou()
        present = (self.cm.sum(axis=1) + self.missed) > 0
        return {
            "iou": {n: round(float(v) * 100, 3) for n, v in zip(names, iou)},
            "miou": round(float(iou.mean()) * 100, 3),
            "miou_present": round(float(iou[present].mean()) * 100, 3) if present.any() else 0.0,
            "coverage": round(self.coverage(), 5),
            "class_coverage": {n: round(float(v), 5) for n, v in zip(names, self.class_coverage())},
            "gt_cells": {n: int(v) for n, v in zip(names, self.cm.sum(axis=1) + self.missed)},
            "confusion": self.cm.tolist(),
            "missed": self.missed.tolist(),
        }
