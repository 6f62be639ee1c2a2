"""``skyeye evaluate``: score a BEV model (and optionally the IPM baseline) on the frames of one or more extracts.

Every frame with ``bev_gt/`` counts, one confusion matrix over all of them (:class:`BevMetrics`). The IPM baseline
is scored on exactly the same frames and cells; a frame without FV labels gives IPM no prediction there (all misses).

The cells scored are the model's grid (``grid=`` without a model): GT on that grid is used as is, GT on a grid exactly
f times finer (an extract made with the default paper grid, scored by a lite model) is reduced by the f x f majority
vote of :func:`skyeye_core.labels.gt_reduction`, with a one-line notice on stderr; IPM is projected onto the same
cells. Other grids are an InputError.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..geometry import GridSpec, level_image, levelling_angles_deg, levelling_rotation
from ..labels import REDUCTION_RULE, gt_reduction
from .bev_metrics import BevMetrics, table1_markdown
from .ipm import ipm_bev
from .predictors import load_predictor

if TYPE_CHECKING:
    from ..data.extract import Extract

__all__ = ["evaluate", "BASELINES", "DISTANCE_BANDS_M", "gt_frames", "band_masks", "band_rows"]

BASELINES = ("ipm",)
DISTANCE_BANDS_M = (0.0, 10.0, 20.0, 35.0, float("inf"))  # forward distance z of a cell's centre, metres


def _band_names(edges_m: tuple[float, ...] = DISTANCE_BANDS_M) -> list[str]:
    """``["0-10", "10-20", ..., "35+"]`` for the band edges (the last band open-ended when its edge is inf)."""
    return [f"{a:g}-{b:g}" if np.isfinite(b) else f"{a:g}+" for a, b in zip(edges_m[:-1], edges_m[1:])]


def band_rows(grid: GridSpec, edges_m: tuple[float, ...] = DISTANCE_BANDS_M) -> dict[str, slice]:
    """BEV rows (z index) of each forward-distance band: ``{"0-10": slice(j0, j1), ...}``.

    Row j belongs to band ``[a, b)`` when the forward distance of its centre, ``z_min + (j + 0.5) * bev_cell_m``, lies
    in it; z grows with j, so each band is one contiguous run of rows and every row is in exactly one band.
    """
    nz = grid.bev_shape_zx[0]
    z_m = grid.z_min_m + (np.arange(nz) + 0.5) * grid.bev_cell_m
    starts = np.searchsorted(z_m, np.asarray(edges_m, dtype=np.float64), side="left")
    return {name: slice(int(j0), int(j1)) for name, j0, j1 in zip(_band_names(edges_m), starts[:-1], starts[1:])}


def band_masks(grid: GridSpec, edges_m: tuple[float, ...] = DISTANCE_BANDS_M) -> dict[str, np.ndarray]:
    """Cells of the BEV grid by forward distance: ``{"0-10": (Z, X) bool, ...}`` (the rows of :func:`band_rows`)."""
    nz, nx = grid.bev_shape_zx
    out = {}
    for name, rows in band_rows(grid, edges_m).items():
        m = np.zeros((nz, nx), bool)
        m[rows] = True
        out[name] = m
    return out


def _band_summary(bands: dict[str, BevMetrics]) -> dict:
    """``{band: {"miou", "per_class", "cells"}}`` of per-band accumulators (no confusion: the total has it)."""
    out = {}
    for name, m in bands.items():
        r = m.result()
        out[name] = {"miou": r["miou"], "per_class": r["per_class"], "cells": r["cells"]}
    return out


def gt_frames(ex: Extract, command: str = "skyeye evaluate") -> list[int]:
    """Indices of the frames of extract ``ex`` that have BEV ground truth; InputError naming ``command`` if none."""
    idx = [f.index for f in ex.frames if ex.listed("bev_gt", f.index)]  # a listed file that is missing: InputError on read
    if not idx:
        raise InputError(f"{command}: {ex.root / 'bev_gt'}: no BEV ground truth in this extract; evaluation needs "
                         "bags with the /bev/ground_truth topic (skyeye simulate records it, skyeye extract writes bev_gt/)")
    return idx


def evaluate(model: Any, extract_dirs: str | Path | Extract | Iterable[str | Path | Extract], baseline: str | None = None, *, every: int = 1, max_frames: int | None = None,
             num_threads: int = 0, progress: bool = False, name: str | None = None,
             command: str = "skyeye evaluate", grid: GridSpec | None = None, level: bool = True) -> dict:
    """Score ``model`` on the BEV GT of ``extract_dirs``.

    Args:
        model: checkpoint / ``.onnx`` path, a SkyEyeNet, or a :class:`~skyeye_core.evaluate.predictors.BevPredictor`;
            None to score only the baseline.
        extract_dirs: one or more extract directories (or Extract objects).
        baseline: None or ``"ipm"`` (scored on the same frames and cells).
        every: use every n-th GT frame of each extract.
        max_frames: at most this many GT frames per extract (after ``every``).
        num_threads: torch / onnxruntime threads (0 = default).
        progress: tqdm progress bar on stderr.
        name: row name of the model in the table (default: run directory or file stem).
        command: named in error messages.
        grid: the BEV grid to score on (default: the model's; without a model, each extract's); the GT is reduced to
            it by :func:`skyeye_core.labels.gt_reduction`.
        level: a camera mounted with pitch or roll (the extract's ``T_base_cam``) has its images levelled
            (:func:`skyeye_core.geometry.level_image`) before the model sees them, so the prediction lies in the
            levelled grid of the GT and IPM; False feeds the images as recorded.
    Returns:
        ``{"model": {"name", "path", "profile", "image_wh", "grid"} | None, "metrics": BevMetrics.result() | None,
        "baselines": {"ipm": result}, "extracts": [{"dir", "frames", "image_wh", "metrics", "baselines"}],
        "frames", "wall_s", "seconds_per_frame", "table_md", "gt_rule"}``; each extract's entry also has
        ``"gt_reduction"`` (GT cells per scored cell along each axis, 1 = none). ``"by_distance"`` gives the same
        metric per forward-distance band of :data:`DISTANCE_BANDS_M` (``{"model": {band: {"miou", "per_class",
        "cells"}}, "ipm": ...}``, over all extracts), to show where in range a model loses.
    Raises:
        InputError: a missing extract or bev_gt/, a missing or damaged frame file, a GT grid that is neither the
            scored grid nor an exact integer refinement of it, an unknown baseline.
    """
    from ..data.extract import Extract

    if baseline is not None and baseline not in BASELINES:
        raise InputError(f"{command}: --baseline {baseline!r}: expected one of {list(BASELINES)}")
    if model is None and baseline is None:
        raise InputError(f"{command}: nothing to evaluate (no model and no baseline)")
    dirs = [extract_dirs] if isinstance(extract_dirs, (str, Path, Extract)) else list(extract_dirs)
    if not dirs:
        raise InputError(f"{command}: no extract directory given")
    if every < 1:
        raise InputError(f"{command}: --every must be >= 1, got {every}")
    exs = [d if isinstance(d, Extract) else Extract(d) for d in dirs]
    plans = [(ex, gt_frames(ex, command)[::every][:max_frames]) for ex in exs]
    pred = load_predictor(model, num_threads=num_threads, name=name) if model is not None else None
    if pred is not None and grid is not None and grid != pred.grid:
        raise InputError(f"{command}: grid {grid.bev_shape_zx} differs from the model's {pred.grid.bev_shape_zx}")
    score_grid = pred.grid if pred is not None else grid
    reducers = [gt_reduction(ex.grid, score_grid or ex.grid, where=f"{command}: {ex.root / 'manifest.json'}")
                for ex, _ in plans]
    for (ex, _), red in zip(plans, reducers):
        if red.applied:
            print(red.notice(f"{command}: {ex.root}"), file=sys.stderr)
    levelling = [levelling_rotation(ex.T_base_cam) if level and pred is not None else None for ex, _ in plans]
    for (ex, _), R in zip(plans, levelling):
        if R is not None:
            pitch, roll = levelling_angles_deg(R)
            print(f"{command}: {ex.root}: camera mounted {pitch:+.2f} deg pitch (down), {roll:+.2f} deg roll "
                  "(manifest T_base_cam): images levelled before the model (--no-level feeds them as recorded)",
                  file=sys.stderr)
    total = BevMetrics()
    total_ipm = BevMetrics()
    by_band = {k: BevMetrics() for k in _band_names()}
    by_band_ipm = {k: BevMetrics() for k in by_band}
    per_extract = []
    n_all = sum(len(f) for _, f in plans)
    from ..progress import progress as progress_bar

    bar = progress_bar(total=n_all, desc="evaluate", unit="frame", enabled=progress)
    t0 = time.perf_counter()
    t_model = 0.0
    try:
        for (ex, frames), red, R_level in zip(plans, reducers, levelling):
            m, m_ipm = BevMetrics(), BevMetrics()
            bands = band_rows(red.model_grid)  # contiguous rows: each band's update counts only its own cells
            for i in frames:
                gt = red(ex.bev_gt(i))
                K = ex.K_of(i)
                if pred is not None:
                    rgb = level_image(ex.rgb(i), K, R_level)
                    ts = time.perf_counter()
                    p = pred.predict(rgb, K)
                    t_model += time.perf_counter() - ts
                    if p.shape != gt.shape:
                        raise InputError(f"{command}: model output {p.shape} differs from {ex.path('bev_gt', i)} {gt.shape}")
                    m.update(p, gt)
                    for k, rows in bands.items():
                        by_band[k].update(p[rows], gt[rows])
                if baseline == "ipm":
                    fv = ex.fv_semantic(i)
                    b = np.full(gt.shape, 255, np.uint8) if fv is None else ipm_bev(fv, K, ex.T_base_cam, red.model_grid)
                    m_ipm.update(b, gt)
                    for k, rows in bands.items():
                        by_band_ipm[k].update(b[rows], gt[rows])
                bar.update(1)
            total.merge(m)
            total_ipm.merge(m_ipm)
            per_extract.append({
                "dir": str(ex.root), "frames": len(frames), "image_wh": list(ex.image_wh), "gt_reduction": red.factor,
                "levelled_pitch_roll_deg": list(levelling_angles_deg(R_level)) if R_level is not None else None,
                "metrics": m.result() if pred is not None else None,
                "baselines": {"ipm": m_ipm.result()} if baseline else {},
            })
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    out: dict = {
        "model": None if pred is None else {
            "name": pred.name, "path": str(model) if isinstance(model, (str, Path)) else None,
            "profile": getattr(pred, "profile", None), "image_wh": list(pred.image_wh) if pred.image_wh else None,
            "grid": pred.grid.to_dict(),
        },
        "metrics": total.result() if pred is not None else None,
        "baselines": {"ipm": total_ipm.result()} if baseline else {},
        "extracts": per_extract,
        "frames": n_all,
        "wall_s": round(wall, 3),
        "seconds_per_frame": round(t_model / n_all, 4) if (pred is not None and n_all) else None,
        "gt_rule": REDUCTION_RULE,
        "by_distance": {k: v for k, v in (("model", _band_summary(by_band) if pred is not None else None),
                                           ("ipm", _band_summary(by_band_ipm) if baseline else None)) if v},
    }
    rows = {}
    if baseline == "ipm":
        rows["IPM"] = dict(out["baselines"]["ipm"], bev_gt=False)
    if pred is not None:
        rows[pred.name] = out["metrics"]
    out["table_md"] = table1_markdown(rows, include_paper=True)
    return out
