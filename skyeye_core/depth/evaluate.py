"""``eval_depth``: predicted depth (``depth_pred/``) against ``depth_gt/``, metric (no median scaling).

Per-image metrics averaged over the images (the KITTI / Monodepth2 protocol), plus the same
over all pixels pooled, and abs rel / delta<1.25 per distance band. GT pixels count where
``min_depth_m < gt <= max_depth_m``; predictions are clipped to that range.

Per FV class (frames with ``fv_semantic/`` of the image's size): abs rel / delta<1.25 pooled over the class's pixels,
at every distance and within ``near_m`` (issue 21's "within 10 m every class" target; near vehicles are where the
photometric loss had no supervision).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..classes import FV_CLASSES
from ..data.extract import Extract
from ..data.files import atomic_write_bytes, atomic_write_json
from ..errors import InputError
from .metrics import METRIC_NAMES, depth_metrics

__all__ = ["eval_depth", "markdown_table", "DEFAULT_BANDS_M", "NEAR_M"]

DEFAULT_BANDS_M = ((0.0, 10.0), (10.0, 20.0), (20.0, 40.0), (40.0, 80.0))
NEAR_M = 10.0  # the "near" range of the per-class table


def _pooled(rows: list[dict]) -> dict:
    n = sum(r["pixels"] for r in rows)
    out = {}
    for k in METRIC_NAMES:
        if k in ("rmse", "rmse_log"):
            out[k] = float(np.sqrt(sum(r[k] ** 2 * r["pixels"] for r in rows) / n))
        else:
            out[k] = float(sum(r[k] * r["pixels"] for r in rows) / n)
    return out


def _band(rows: list[dict]) -> dict:
    """``pixels`` and the pooled ``abs_rel`` / ``a1`` of per-image metric rows (only ``pixels`` = 0 when empty)."""
    if not rows:
        return {"pixels": 0}
    pooled = _pooled(rows)
    return {"pixels": sum(r["pixels"] for r in rows), "abs_rel": pooled["abs_rel"], "a1": pooled["a1"]}


def markdown_table(result: dict) -> str:
    """The Markdown table of :func:`eval_depth`'s result."""
    names = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")
    heads = ("abs rel", "sq rel", "RMSE (m)", "RMSE log", "δ<1.25", "δ<1.25²", "δ<1.25³")
    lines = ["| | " + " | ".join(heads) + " |", "|---" * (len(heads) + 1) + "|"]
    for label, key in (("per-image mean", "mean"), ("pixels pooled", "pooled")):
        lines.append(f"| {label} | " + " | ".join(f"{result[key][k]:.3f}" for k in names) + " |")
    lines.append("")
    lines.append("| distance band | pixels | abs rel | δ<1.25 |")
    lines.append("|---|---|---|---|")
    for b in result["bands"]:
        if b["pixels"]:
            lines.append(f"| {b['min_m']:g}-{b['max_m']:g} m | {b['pixels']} | {b['abs_rel']:.3f} | {b['a1']:.3f} |")
    if result.get("classes"):
        near = result["near_m"]
        lines.append("")
        lines.append(f"| FV class | pixels | abs rel | δ<1.25 | pixels <= {near:g} m | abs rel <= {near:g} m | δ<1.25 <= {near:g} m |")
        lines.append("|---|---|---|---|---|---|---|")
        for c in result["classes"]:
            a, n = c["all"], c["near"]
            cells = [f"{a['pixels']}", f"{a['abs_rel']:.3f}" if a["pixels"] else "-", f"{a['a1']:.3f}" if a["pixels"] else "-",
                     f"{n['pixels']}", f"{n['abs_rel']:.3f}" if n["pixels"] else "-", f"{n['a1']:.3f}" if n["pixels"] else "-"]
            lines.append(f"| {c['class']} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"{result['images']} images, GT {result['min_depth_m']:g}-{result['max_depth_m']:g} m, metric (no median scaling).")
    return "\n".join(lines) + "\n"


def eval_depth(extract_dir: str | Path, out: str | Path | None = None, min_depth_m: float = 1e-3,
               max_depth_m: float = 80.0, bands: tuple[tuple[float, float], ...] = DEFAULT_BANDS_M,
               near_m: float = NEAR_M, log: Callable[[str], object] = print) -> dict:
    """Score ``depth_pred/`` against ``depth_gt/``; writes ``out`` (default DIR/depth_eval.json) and a
    ``.md`` beside it, prints the table, returns the result dict.

    Raises:
        InputError: no frame has both a prediction and GT.
    """
    ex = Extract(extract_dir)
    rows, band_rows = [], [[] for _ in bands]
    class_rows: dict[tuple[int, str], list[dict]] = {}  # (FV class id, "all" / "near") -> per-image metrics
    label_mismatch = 0  # frames whose fv_semantic/ is not the depth's size (left out of the per-class table)
    for f in ex.frames:
        gt = ex.depth_gt(f.index)
        if gt is None:
            continue
        pred = ex.depth_pred(f.index)
        if pred is None:
            continue
        if pred.shape != gt.shape:
            raise InputError(f"{ex.path('depth_pred', f.index)}: shape {pred.shape}, expected the GT's {gt.shape}")
        m = depth_metrics(pred, gt, min_depth_m, max_depth_m)
        if m is None:
            continue
        rows.append(m)
        for k, (lo, hi) in enumerate(bands):
            mb = depth_metrics(pred, gt, min_depth_m, max_depth_m, mask=(gt > lo) & (gt <= hi))
            if mb:
                band_rows[k].append(mb)
        sem = ex.fv_semantic(f.index)
        if sem is not None and sem.shape != gt.shape:
            label_mismatch += 1
        elif sem is not None:
            for c in np.unique(sem):
                if c >= len(FV_CLASSES):
                    continue
                for part, mask in (("all", sem == c), ("near", (sem == c) & (gt <= near_m))):
                    mc = depth_metrics(pred, gt, min_depth_m, max_depth_m, mask=mask)
                    if mc:
                        class_rows.setdefault((int(c), part), []).append(mc)
    n_gt = sum(1 for f in ex.frames if f.has.get("depth_gt"))
    if not rows:
        why = "no depth_gt/ in the extract" if n_gt == 0 else "no depth_pred/ for the frames with GT (run skyeye predict-depth)"
        raise InputError(f"{ex.root}: nothing to evaluate: {why}")
    result = {
        "extract": str(ex.root),
        "images": len(rows),
        "images_with_gt": n_gt,
        "min_depth_m": min_depth_m,
        "max_depth_m": max_depth_m,
        "median_scaling": False,
        "mean": {k: float(np.mean([r[k] for r in rows])) for k in METRIC_NAMES},
        "pooled": _pooled(rows),
        "bands": [{"min_m": lo, "max_m": hi, **_band(br)} for (lo, hi), br in zip(bands, band_rows)],
    }
    if class_rows:
        result["near_m"] = float(near_m)
        result["classes"] = [
            {"class": name, **{part: _band(class_rows.get((c, part), [])) for part in ("all", "near")}}
            for c, name in enumerate(FV_CLASSES) if (c, "all") in class_rows
        ]
    if label_mismatch:
        result["classes_frames_skipped"] = label_mismatch
        log(f"eval-depth: {ex.root / 'fv_semantic'}: {label_mismatch} frames with labels of another size than "
            "depth_gt/ are left out of the per-class table")
    src = ex.root / "depth_pred" / "_source.json"
    if src.is_file():
        result["prediction_source"] = json.loads(src.read_text())
    out = Path(out) if out else ex.root / "depth_eval.json"
    atomic_write_json(out, result)
    table = markdown_table(result)
    atomic_write_bytes(out.with_suffix(".md"), table.encode())
    log(table)
    return result
