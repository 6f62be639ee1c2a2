"""Score the fused map against BEV ground truth accumulated into the same odom-frame map (replay, benchmarks).

:class:`FusionScorer` takes one frame at a time: the model's ``bev_classes`` / ``bev_confidence``, the frame's
BEV GT and the poses. It keeps

* the fused map (:class:`~skyeye_core.fusion.LocalMap` of the predictions);
* a GT map on the same window (:class:`LabelMap`: each cell holds the GT class of the newest frame that had
  GT there; moved objects are where the GT saw them last);
* :class:`~skyeye_core.evaluate.bev_metrics.BevMetrics` accumulators (one confusion matrix each, IoU in %):
  ``map``: fused vs GT map on the cells both have observed, summed over the frames (the headline number);
  ``view``: the fused map read back at the current frame's grid cells vs that frame's GT (the same cells as
  the single-frame score, so the two compare like for like), split at half the grid depth into ``near`` and
  ``far``; ``single``: the frame's own prediction vs its GT, split the same way.

``result()`` gives ``{"miou", "miou_present", "per_class", "observed_area_m2", "frames", "view", "single",
"delta_pp"}``: the ``fused`` section of replay's metrics.json.
"""

from __future__ import annotations

import numpy as np

from ..classes import BEV_CLASSES, IGNORE_ID
from ..evaluate.bev_metrics import BevMetrics
from ..geometry import GridSpec, transform_points
from .config import FusionConfig
from .local_map import LocalMap
from .window import RollingWindow

__all__ = ["LabelMap", "FusionScorer"]


class LabelMap:
    """Newest-label map on a :class:`RollingWindow` (the GT side of the comparison)."""

    def __init__(self, grid: GridSpec, size_m: float) -> None:
        self.grid = grid
        self.window = RollingWindow(grid.bev_cell_m, size_m)
        self._labels = np.full(self.window.n ** 2, IGNORE_ID, np.uint8)
        self._ones = np.ones(grid.bev_shape_zx, np.float32)
        self._out = np.empty(self.window.shape, np.uint8)

    def move_to(self, ox: int, oy: int) -> None:
        n = self.window.n
        lab = self._labels.reshape(n, n)
        rows, cols = self.window.move_to(ox, oy)
        for r in rows:
            lab[r] = IGNORE_ID
        for c in cols:
            lab[:, c] = IGNORE_ID

    def update(self, classes_zx: np.ndarray, T_odom_grid: np.ndarray, ground_y_m: float) -> None:
        s = self.window.sample_frame(self.grid, np.ascontiguousarray(classes_zx, np.uint8), self._ones,
                                     T_odom_grid, ground_y_m)
        self._labels[s.idx] = s.k

    def view(self) -> np.ndarray:
        """(n, n) uint8 labels in the OccupancyGrid layout, 255 = never observed."""
        n = self.window.n
        return self.window.unroll(self._labels.reshape(n, n), self._out)


def _bev_to_view(fused: LocalMap, grid: GridSpec, T_odom_grid: np.ndarray, ground_y_m: float) -> np.ndarray:
    """The fused class of every cell of a frame's grid (Z, X) uint8 (the map cell holding each cell centre)."""
    x, z = grid.bev_centres_m()
    X, Z = np.meshgrid(x, z)
    p = np.stack([X.ravel(), np.full(X.size, ground_y_m), Z.ravel()], 1)
    return fused.lookup(transform_points(T_odom_grid, p)[:, :2]).reshape(grid.bev_shape_zx)


class FusionScorer:
    """Fused vs single-frame scores of one drive (frames in stamp order).

    Args:
        grid: the model's GridSpec (predictions and GT on it).
        config: fusion parameters.
        class_names: model class names.
        score_every: compare the whole maps every this many frames (the view and single scores use every frame).
    """

    def __init__(self, grid: GridSpec, config: FusionConfig | None = None,
                 class_names: tuple[str, ...] = BEV_CLASSES, score_every: int = 1) -> None:
        self.grid = grid
        self.config = config or FusionConfig()
        self.fused = LocalMap(grid, self.config, class_names)
        self.gt = LabelMap(grid, self.config.size_m)
        self.score_every = max(1, int(score_every))
        C = len(class_names)
        self.metrics = {k: BevMetrics(C) for k in ("map", "view", "view_near", "view_far",
                                                   "single", "single_near", "single_far")}
        nz, nx = grid.bev_shape_zx
        self._far = np.zeros((nz, nx), bool)
        self._far[nz // 2:] = True
        self._areas: list[float] = []
        self.frames = 0

    def reset_maps(self) -> None:
        """Odometry reset: both maps start again (scores so far are kept)."""
        self.fused.reset()
        self.gt = LabelMap(self.grid, self.config.size_m)

    def add(self, pred_classes: np.ndarray, pred_confidence: np.ndarray | None, gt_classes: np.ndarray,
            T_odom_grid: np.ndarray, ground_y_m: float, T_odom_grid_gt: np.ndarray | None = None) -> None:
        """One frame: prediction and GT (Z, X) tensor views; ``T_odom_grid_gt`` if the GT's grid frame differs
        (e.g. the levelled frame of a pitched camera; default ``T_odom_grid``)."""
        gt = np.asarray(gt_classes, np.uint8)
        pred = np.asarray(pred_classes, np.uint8)
        m = self.metrics
        m["single"].update(pred, gt)
        m["single_near"].update(pred, gt, ~self._far)
        m["single_far"].update(pred, gt, self._far)
        self.fused.update(pred, pred_confidence, T_odom_grid, ground_y_m)
        T_gt = T_odom_grid if T_odom_grid_gt is None else T_odom_grid_gt
        self.gt.move_to(self.fused.window.ox, self.fused.window.oy)
        self.gt.update(gt, T_gt, ground_y_m)
        view = _bev_to_view(self.fused, self.grid, T_gt, ground_y_m)
        m["view"].update(view, gt)
        m["view_near"].update(view, gt, ~self._far)
        m["view_far"].update(view, gt, self._far)
        if self.frames % self.score_every == 0:
            fv = self.fused.view()
            gv = self.gt.view()
            both = fv.observed & (gv != IGNORE_ID)
            m["map"].update(fv.classes, gv, both)
            self._areas.append(fv.observed_area_m2)
        self.frames += 1

    def result(self) -> dict:
        """The ``fused`` section of metrics.json (IoU in percent)."""
        r = {k: v.result() for k, v in self.metrics.items()}
        mp = r["map"]

        def brief(res: dict) -> dict:
            return {"miou": res["miou"], "miou_present": res["miou_present"], "per_class": res["per_class"]}

        out = {
            "miou": mp["miou"],
            "miou_present": mp["miou_present"],
            "per_class": mp["per_class"],
            "observed_area_m2": round(float(np.mean(self._areas)), 1) if self._areas else 0.0,
            "observed_area_m2_last": round(self._areas[-1], 1) if self._areas else 0.0,
            "frames": self.frames,
            "cells": mp["cells"],
            "config": {k: getattr(self.config, k) for k in self.config.__dataclass_fields__},
            "view": {**brief(r["view"]), "near": brief(r["view_near"]), "far": brief(r["view_far"])},
            "single": {**brief(r["single"]), "near": brief(r["single_near"]), "far": brief(r["single_far"])},
        }
        out["delta_pp"] = {
            "map_vs_single": round(mp["miou"] - r["single"]["miou"], 3),
            "view_vs_single": round(r["view"]["miou"] - r["single"]["miou"], 3),
            "near": round(r["view_near"]["miou"] - r["single_near"]["miou"], 3),
            "far": round(r["view_far"]["miou"] - r["single_far"]["miou"], 3),
        }
        return out
