"""The quality report (``report.json``) and the side-by-side pictures of a pseudolabel run.

Quality is measured against ``bev_gt/`` on the cells where both are known (IoU per class, mIoU over all 8 BEV
classes, skyeye-reference.md section 6); coverage is the fraction of GT-known cells that got a label.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from ..classes import BEV_CLASSES, BEV_PALETTE, FV_PALETTE, colorize
from ..data.files import atomic_write_bytes, atomic_write_json
from ..evaluate.confusion import ConfusionMeter
from ..geometry import tensor_to_picture

__all__ = ["side_by_side", "write_side_by_side", "build_report", "write_report", "summarise_seconds"]

_GAP = 8


def _panel(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize ``img`` (h, w, 3) to ``width`` keeping its aspect, on a grey ``height`` x ``width`` canvas (top)."""
    h, w = img.shape[:2]
    nh = max(1, int(round(h * width / w)))
    out = np.full((max(height, nh), width, 3), 40, np.uint8)
    out[:nh] = cv2.resize(img, (width, nh), interpolation=cv2.INTER_NEAREST)
    return out


def side_by_side(fv_labels: np.ndarray, pseudolabel_zx: np.ndarray, gt_zx: np.ndarray | None = None,
                 rgb: np.ndarray | None = None) -> np.ndarray:
    """Picture (H', W', 3) uint8 RGB: FV label (over the RGB image, if given) | pseudolabel | GT.

    BEV maps are shown in the picture view (forward up, left on the left); black = no label.
    """
    pl = colorize(tensor_to_picture(pseudolabel_zx), BEV_PALETTE)
    z, x = pl.shape[:2]
    fv = colorize(fv_labels, FV_PALETTE)
    left = fv if rgb is None else np.concatenate([fv, np.asarray(rgb, np.uint8)], axis=0)
    panels = [_panel(left, x, z), pl]
    panels.append(colorize(tensor_to_picture(gt_zx), BEV_PALETTE) if gt_zx is not None else np.full_like(pl, 40))
    hh = max(p.shape[0] for p in panels)
    canvas = np.full((hh, sum(p.shape[1] for p in panels) + _GAP * (len(panels) - 1), 3), 255, np.uint8)
    c = 0
    for p in panels:
        canvas[: p.shape[0], c : c + p.shape[1]] = p
        c += p.shape[1] + _GAP
    return canvas


def write_side_by_side(path: Path, picture_rgb: np.ndarray) -> None:
    """PNG written atomically."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(picture_rgb[:, :, ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise OSError(f"{path}: PNG encoding failed")
    atomic_write_bytes(Path(path), buf.tobytes())


def summarise_seconds(values: list[float]) -> dict:
    """Mean / median / max of a list of durations (seconds)."""
    if not values:
        return {"mean": None, "median": None, "max": None, "count": 0}
    a = np.asarray(values, dtype=np.float64)
    return {"mean": round(float(a.mean()), 5), "median": round(float(np.median(a)), 5), "max": round(float(a.max()), 5),
            "count": int(a.size)}


def build_report(*, meter: ConfusionMeter, evaluated: int, frames: dict, timing: dict, memory: dict, params: dict) -> dict:
    """The JSON of ``report.json``: quality (IoU in percent), frame counts, timing, memory and the parameters."""
    q = meter.to_dict(BEV_CLASSES)
    q["evaluated_frames"] = int(evaluated)
    q["note"] = "IoU over cells where pseudolabel and GT are both known; coverage = labelled fraction of GT-known cells"
    return {"quality": q, "frames": frames, "timing": timing, "memory": memory, "params": params,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def write_report(path: Path, report: dict) -> None:
    """``report.json`` written atomically."""
    atomic_write_json(Path(path), report, indent=1)
