"""``skyeye evaluate MODEL DIR --compare MODEL2``: two models (e.g. fp32 and int8) scored on the same frames.

One pass over the frames runs both models on each frame (:class:`PairPredictor`, through
:func:`skyeye_core.evaluate.evaluate`); a second pass scores the recorded predictions of the second model against
the same GT (no model runs). The result is the first model's :func:`~skyeye_core.evaluate.evaluate` result plus
``"compare"``: the second model's metrics, the per-class IoU difference (second - first, percentage points), the
fraction of GT-known cells and of all cells where the two models give the same class, and both models' seconds per
frame; ``table_md`` shows both rows and the difference.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["PairPredictor", "compare_models", "difference_markdown"]


class PairPredictor:
    """Runs ``a`` and ``b`` on every frame; returns ``a``'s prediction and records ``b``'s and their agreement.

    Args:
        a, b: :class:`~skyeye_core.evaluate.predictors.BevPredictor` objects with the same grid.
    """

    def __init__(self, a, b) -> None:
        if a.grid != b.grid:
            raise InputError(f"--compare: the models' BEV grids differ ({a.grid.bev_shape_zx} vs {b.grid.bev_shape_zx})")
        self.a, self.b = a, b
        self.name, self.grid, self.image_wh = a.name, a.grid, a.image_wh
        self.profile = getattr(a, "profile", None)
        self.b_preds: list[np.ndarray] = []
        self.same_cells = 0
        self.cells = 0
        self.seconds = [0.0, 0.0]

    def predict(self, image_rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        pa = self.a.predict(image_rgb, K)
        t1 = time.perf_counter()
        pb = self.b.predict(image_rgb, K)
        self.seconds[0] += t1 - t0
        self.seconds[1] += time.perf_counter() - t1
        self.b_preds.append(pb)
        self.same_cells += int(np.count_nonzero(pa == pb))
        self.cells += pa.size
        return pa


class _Replay:
    """Predictor double that returns recorded predictions in call order (the second scoring pass)."""

    def __init__(self, name: str, grid, image_wh, preds: list[np.ndarray]) -> None:
        self.name, self.grid, self.image_wh = name, grid, image_wh
        self.preds = iter(preds)

    def predict(self, image_rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        return next(self.preds)


def difference_markdown(name_a: str, name_b: str, ra: dict, rb: dict) -> str:
    """One Markdown table row per class: IoU of both and ``b - a`` in percentage points, then mIoU."""
    lines = [f"| class | {name_a} IoU | {name_b} IoU | difference (pp) |", "|---|---|---|---|"]
    for c, va in ra["per_class"].items():
        vb = rb["per_class"][c]
        absent = "" if ra["present"].get(c, True) else " (absent)"
        lines.append(f"| {c}{absent} | {va:.2f} | {vb:.2f} | {vb - va:+.2f} |")
    lines.append(f"| **mIoU** | {ra['miou']:.2f} | {rb['miou']:.2f} | {rb['miou'] - ra['miou']:+.2f} |")
    lines.append(f"| mIoU (present) | {ra['miou_present']:.2f} | {rb['miou_present']:.2f} | "
                 f"{rb['miou_present'] - ra['miou_present']:+.2f} |")
    return "\n".join(lines) + "\n"


def compare_models(model_a: Any, model_b: Any, extract_dirs: str | Path | Iterable[str | Path], *,
                   every: int = 1, max_frames: int | None = None, num_threads: int = 0, progress: bool = False,
                   name: str | None = None, name_b: str | None = None, baseline: str | None = None,
                   command: str = "skyeye evaluate", level: bool = True) -> dict:
    """Score ``model_a`` and ``model_b`` on the same frames and cells (see the module docstring).

    Args: as :func:`skyeye_core.evaluate.evaluate`; ``name_b`` names the second model's row (default its file stem).
    Returns:
        ``evaluate(model_a, ...)``'s result with ``"compare": {"model": {"name", "path"}, "metrics", "diff_pp":
        {class: IoU_b - IoU_a}, "miou_diff_pp", "class_agreement", "seconds_per_frame": [a, b]}`` and ``table_md``
        with both rows and the difference table.
    """
    from ..evaluate import evaluate, table1_markdown
    from ..evaluate.predictors import load_predictor

    pa = load_predictor(model_a, num_threads=num_threads, name=name)
    pb = load_predictor(model_b, num_threads=num_threads, name=name_b)
    if pb.name == pa.name:
        pb.name = pb.name + " (compare)"
    if tuple(pa.image_wh or ()) != tuple(pb.image_wh or ()):
        raise InputError(f"{command}: --compare: input sizes differ ({pa.image_wh} vs {pb.image_wh})")
    pair = PairPredictor(pa, pb)
    res = evaluate(pair, extract_dirs, baseline=baseline, every=every, max_frames=max_frames, progress=progress,
                   command=command, level=level)
    res_b = evaluate(_Replay(pb.name, pb.grid, pb.image_wh, pair.b_preds), extract_dirs, every=every,
                     max_frames=max_frames, command=command, level=level)
    ra, rb = res["metrics"], res_b["metrics"]
    n = max(res["frames"], 1)
    if isinstance(model_a, (str, Path)) and res["model"] is not None:
        res["model"]["path"] = str(model_a)
    res["seconds_per_frame"] = round(pair.seconds[0] / n, 4)
    res["compare"] = {
        "model": {"name": pb.name, "path": str(model_b) if isinstance(model_b, (str, Path)) else None},
        "metrics": rb,
        "diff_pp": {c: round(rb["per_class"][c] - ra["per_class"][c], 3) for c in ra["per_class"]},
        "miou_diff_pp": round(rb["miou"] - ra["miou"], 3),
        "class_agreement": round(pair.same_cells / pair.cells, 5) if pair.cells else None,
        "seconds_per_frame": [round(pair.seconds[0] / n, 4), round(pair.seconds[1] / n, 4)],
    }
    rows = {}
    if baseline == "ipm":
        rows["IPM"] = dict(res["baselines"]["ipm"], bev_gt=False)
    rows[pa.name] = ra
    rows[pb.name] = rb
    agree = res["compare"]["class_agreement"]
    res["table_md"] = (table1_markdown(rows, include_paper=False) + "\n" + difference_markdown(pa.name, pb.name, ra, rb)
                       + f"\nsame class in {100 * agree:.2f} % of all cells; model seconds per frame: "
                         f"{pa.name} {res['compare']['seconds_per_frame'][0]}, {pb.name} "
                         f"{res['compare']['seconds_per_frame'][1]}\n")
    return res
