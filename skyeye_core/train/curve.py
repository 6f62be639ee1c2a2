"""``RUN/curve.png``: training loss and val mIoU of one or more runs against samples seen (OpenCV, no matplotlib).

Two panels, one above the other, sharing the x axis (samples; steps for a ``metrics.jsonl`` whose rows lack
``samples``): the top one the training loss (the mean of each ``log_every`` interval), the bottom one the val mIoU
of every validation (the selecting labels; the GT mIoU of a pseudolabel-selected run as a thin line of the same
colour), the best validation ringed, the end-of-run validations after precise BN / logit adjustment
(``"finalised": true``) as a filled square. Axes carry numbers; runs get a legend.

Library: :func:`plot_curve` (one run), :func:`plot_curves` (several, e.g. pretrained vs from scratch).
Command line::

    python -m skyeye_core.train.curve RUN/metrics.jsonl out.png
    python -m skyeye_core.train.curve pretrained=runs/a/metrics.jsonl scratch=runs/b/metrics.jsonl out.png
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from ..atomic import atomic_write_bytes
from ..errors import InputError

__all__ = ["plot_curve", "plot_curves", "read_metrics", "CURVE_WH", "main"]

CURVE_WH = (960, 720)  # (W, H) of the picture
_COLOURS = [(180, 100, 30), (30, 120, 230), (60, 160, 60), (40, 40, 200), (150, 80, 150), (0, 150, 170)]  # BGR
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_MARGIN = (80, 20, 30, 50)  # left, right, top, bottom of each panel


def read_metrics(path: str | Path) -> dict:
    """``{"train": [(x, loss)], "val": [(x, miou, miou_gt | None, finalised | None)], "x": "samples" | "step",
    "labels": str | None, "best": (x, miou) | None}`` from a ``metrics.jsonl`` (``best``: the last row marked
    ``"best": true``, i.e. what ``best.pt`` holds)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such metrics file (a run writes RUN/metrics.jsonl)")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                raise InputError(f"{path}:{n}: not a JSON line") from None
    use_samples = all("samples" in r for r in rows if "step" in r and "event" not in r)
    key = "samples" if use_samples else "step"
    train = [(float(r[key]), float(r["loss"])) for r in rows
             if r.get("split", "train") == "train" and "loss" in r and key in r and math.isfinite(float(r["loss"]))]
    val = [(float(r[key]), float(r["miou"]), r.get("miou_gt"), r.get("finalised")) for r in rows
           if r.get("split") == "val" and key in r]
    labels = next((r.get("labels") for r in rows if r.get("split") == "val"), None)
    marked = [r for r in rows if r.get("split") == "val" and r.get("best") and key in r]
    best = (float(marked[-1][key]), float(marked[-1]["miou"])) if marked else None
    if best is None:  # rows written before the "best" field: the first maximum of the in-run validations
        for x, m, _, f in val:
            if f is None and (best is None or m > best[1]):
                best = (x, m)
    return {"train": train, "val": val, "x": key, "labels": labels, "best": best}


def _nice_ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    if not math.isfinite(lo) or not math.isfinite(hi) or hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(n, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    return [first + i * step for i in range(int((hi - first) / step + 1e-9) + 1)]


def _fmt(v: float) -> str:
    if abs(v) >= 1000:
        return f"{v / 1000:g}k"
    return f"{v:g}" if abs(v) >= 1 or v == 0 else f"{v:.2g}"


class _Panel:
    def __init__(self, img, box, x_range, y_range, title, ylabel, xlabel):
        self.img, (self.x0, self.y0, self.x1, self.y1) = img, box
        self.xr, self.yr = x_range, y_range
        cv2.rectangle(img, (self.x0, self.y0), (self.x1, self.y1), (0, 0, 0), 1)
        for t in _nice_ticks(*x_range):
            px = self.px(t, self.yr[0])[0]
            cv2.line(img, (px, self.y0), (px, self.y1), (225, 225, 225), 1)
            cv2.line(img, (px, self.y1), (px, self.y1 + 5), (0, 0, 0), 1)
            s = _fmt(t)
            tw = cv2.getTextSize(s, _FONT, 0.45, 1)[0][0]
            cv2.putText(img, s, (px - tw // 2, self.y1 + 20), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        for t in _nice_ticks(*y_range):
            py = self.px(self.xr[0], t)[1]
            cv2.line(img, (self.x0, py), (self.x1, py), (225, 225, 225), 1)
            cv2.line(img, (self.x0 - 5, py), (self.x0, py), (0, 0, 0), 1)
            s = _fmt(t)
            tw = cv2.getTextSize(s, _FONT, 0.45, 1)[0][0]
            cv2.putText(img, s, (self.x0 - 8 - tw, py + 5), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.rectangle(img, (self.x0, self.y0), (self.x1, self.y1), (0, 0, 0), 1)
        cv2.putText(img, title, (self.x0, self.y0 - 8), _FONT, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, xlabel, ((self.x0 + self.x1) // 2 - 30, self.y1 + 40), _FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        # the y label, written sideways
        size = cv2.getTextSize(ylabel, _FONT, 0.5, 1)[0]
        lab = np.full((size[1] + 8, size[0] + 4, 3), 255, np.uint8)
        cv2.putText(lab, ylabel, (2, size[1] + 2), _FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        lab = cv2.rotate(lab, cv2.ROTATE_90_COUNTERCLOCKWISE)
        cy = (self.y0 + self.y1) // 2 - lab.shape[0] // 2
        if cy >= 0 and cy + lab.shape[0] <= img.shape[0] and lab.shape[1] + 4 < self.x0:
            img[cy:cy + lab.shape[0], 4:4 + lab.shape[1]] = lab

    def px(self, x: float, y: float) -> tuple[int, int]:
        fx = (x - self.xr[0]) / max(self.xr[1] - self.xr[0], 1e-12)
        fy = (y - self.yr[0]) / max(self.yr[1] - self.yr[0], 1e-12)
        return (int(round(self.x0 + fx * (self.x1 - self.x0))), int(round(self.y1 - fy * (self.y1 - self.y0))))

    def line(self, pts, colour, thickness=2) -> None:
        if len(pts) >= 2:
            arr = np.array([self.px(x, y) for x, y in pts], np.int32)
            cv2.polylines(self.img, [arr], False, colour, thickness, cv2.LINE_AA)

    def dot(self, x, y, colour, kind="dot") -> None:
        c = self.px(x, y)
        if kind == "ring":
            cv2.circle(self.img, c, 8, colour, 2, cv2.LINE_AA)
        elif kind == "square":
            cv2.rectangle(self.img, (c[0] - 5, c[1] - 5), (c[0] + 5, c[1] + 5), colour, -1)
        else:
            cv2.circle(self.img, c, 3, colour, -1, cv2.LINE_AA)


def plot_curves(runs, out_png: str | Path, size_wh: tuple[int, int] = CURVE_WH, title: str | None = None) -> Path:
    """Draw several runs' ``metrics.jsonl`` into one picture (written atomically).

    Args:
        runs: ``[(label, metrics_jsonl), ...]``.
        out_png: the PNG to write.
        size_wh: (W, H) of the picture.
        title: optional first line.
    Returns:
        ``out_png``.
    """
    data = [(str(lab), read_metrics(p)) for lab, p in runs]
    if not data:
        raise InputError("plot_curves: no run given")
    key = "samples" if all(d["x"] == "samples" for _, d in data) else "step"
    if key == "step" and any(d["x"] == "samples" for _, d in data):  # mixed files: re-read all by step
        data = [(lab, _by_step(p)) for (lab, _), (_, p) in zip(data, runs)]
    w, h = int(size_wh[0]), int(size_wh[1])
    img = np.full((h, w, 3), 255, np.uint8)
    top = 30 if title else 0
    if title:
        cv2.putText(img, title, (_MARGIN[0], 22), _FONT, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    xs = [x for _, d in data for x, *_ in d["train"] + d["val"]]
    x_range = (0.0, max(xs) * 1.03 if xs else 1.0)
    losses = [y for _, d in data for _, y in d["train"]]
    lo_hi = (0.0, max(losses) * 1.05 if losses else 1.0)
    vals = [v for _, d in data for _, m, g, _ in d["val"] for v in (m, g) if v is not None]
    v_range = (0.0, min(100.0, max(10.0, math.ceil(max(vals) * 1.1 / 5) * 5)) if vals else 10.0)
    ph = (h - top) // 2
    lm, rm, tm, bm = _MARGIN
    xlabel = "samples seen" if key == "samples" else "optimiser steps"
    p1 = _Panel(img, (lm, top + tm, w - rm, top + ph - bm), x_range, lo_hi, "training loss (mean per log interval)",
                "loss", xlabel)
    sel = {d["labels"] for _, d in data if d["labels"]}
    has_gt = any(g is not None for _, d in data for _, _, g, _ in d["val"])
    p2 = _Panel(img, (lm, top + ph + tm, w - rm, h - bm), x_range, v_range,
                f"val mIoU (%) on {'/'.join(sorted(sel)) or 'val'} labels; "
                + ("thin: BEV GT (logged, not selecting); " if has_gt else "") + "ring: best, square: finalised",
                "mIoU %", xlabel)
    for n, (lab, d) in enumerate(data):
        colour = _COLOURS[n % len(_COLOURS)]
        p1.line(d["train"], colour)
        inrun = [(x, m) for x, m, _, f in d["val"] if not f]
        p2.line(inrun, colour)
        for x, m in inrun:
            p2.dot(x, m, colour)
        gts = [(x, g) for x, _, g, f in d["val"] if not f and g is not None]
        p2.line(gts, colour, 1)
        for x, m, _, f in d["val"]:
            if f:
                p2.dot(x, m, colour, "square")
        if d["best"] is not None:
            p2.dot(*d["best"], colour, "ring")
        if len(data) > 1 or lab:
            y = top + tm + 20 + 20 * n
            cv2.line(img, (w - rm - 200, y - 5), (w - rm - 175, y - 5), colour, 3)
            best = f" (best {d['best'][1]:.1f})" if d["best"] else ""
            cv2.putText(img, f"{lab}{best}", (w - rm - 168, y), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise InputError(f"{out_png}: could not encode the picture")
    atomic_write_bytes(out_png, buf.tobytes())
    return Path(out_png)


def _by_step(path) -> dict:
    d = read_metrics(path)
    if d["x"] == "step":
        return d
    rows = [json.loads(ln) for ln in Path(path).read_text().splitlines() if ln.strip()]
    per_sample = {r["samples"]: r["step"] for r in rows if "samples" in r and "step" in r}
    conv = lambda x: float(per_sample.get(x, x))  # noqa: E731
    d["train"] = [(conv(x), y) for x, y in d["train"]]
    d["val"] = [(conv(x), *rest) for x, *rest in d["val"]]
    d["best"] = None if d["best"] is None else (conv(d["best"][0]), d["best"][1])
    d["x"] = "step"
    return d


def plot_curve(metrics_jsonl: str | Path, out_png: str | Path, size_wh: tuple[int, int] = CURVE_WH,
               title: str | None = None) -> Path:
    """``RUN/curve.png`` of one run (see the module docstring); written atomically."""
    return plot_curves([("", metrics_jsonl)], out_png, size_wh, title)


def main(argv: list[str] | None = None) -> int:
    """``python -m skyeye_core.train.curve [LABEL=]METRICS.jsonl [...] OUT.png``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2 or not args[-1].lower().endswith(".png"):
        print("usage: python -m skyeye_core.train.curve [LABEL=]RUN/metrics.jsonl [...] OUT.png", file=sys.stderr)
        return 2
    runs = []
    for a in args[:-1]:
        lab, _, p = a.rpartition("=") if "=" in a else ("", "", a)
        runs.append((lab or (Path(p).parent.name if len(args) > 2 else ""), p))
    try:
        plot_curves(runs, args[-1])
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(args[-1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
