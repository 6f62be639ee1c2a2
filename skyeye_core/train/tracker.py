"""The validation curve of a run: best value, ``best.pt`` and early stopping (:class:`ValTracker`).

After each validation the trainer calls :meth:`ValTracker.record`: it writes the ``"split": "val"`` row of
``RUN/metrics.jsonl`` (DESIGN.md section 8), saves ``RUN/best.pt`` (the project checkpoint format, atomic, its
extra holding ``best: {"step", "miou", "labels"}``) when the val mIoU beats the best so far, redraws
``RUN/curve.png`` and counts validations without an improvement of more than ``early_stop_min_delta`` mIoU points
over the best (:attr:`stop` once the count reaches ``early_stop_patience``).

The state (best step and mIoU, the count) travels in every checkpoint's extra (``val_state``), so ``--resume``
continues it exactly; a checkpoint without it is rebuilt from the val rows of ``metrics.jsonl`` and ``best.pt``.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..model.checkpoint import read_checkpoint, save_checkpoint

__all__ = ["ValTracker", "val_row"]


def val_row(result: dict, step: int, samples: int, wall_s: float, finalised: bool | None = None) -> dict:
    """The metrics.jsonl row of one validation result (:meth:`ValSet.run`)."""
    row = {"step": int(step), "samples": int(samples), "split": "val", "miou": result["miou"],
           "per_class": result["per_class"], "labels": result["labels"]}
    for k in ("miou_gt", "per_class_gt"):
        if k in result:
            row[k] = result[k]
    row["frames"] = result.get("frames")
    row["val_s"] = result.get("val_s")
    row["wall_s"] = round(float(wall_s), 3)
    if finalised is not None:
        row["finalised"] = bool(finalised)
    return row


class ValTracker:
    """Best value, ``best.pt`` and the early-stop count of one run (only the main process writes files).

    Args:
        run: run directory.
        patience: ``early_stop_patience`` (0 = never stop).
        min_delta: ``early_stop_min_delta`` in mIoU points.
        write: this process writes ``best.pt``, ``metrics.jsonl`` rows and ``curve.png``.
    """

    def __init__(self, run: Path, patience: int, min_delta: float, write: bool = True) -> None:
        self.run, self.patience, self.min_delta, self.write = Path(run), int(patience), float(min_delta), write
        self.best_miou = -math.inf
        self.best_step: int | None = None
        self.bad = 0
        self.stop = False
        self._replay_step: int | None = None  # a best.pt newer than the resumed checkpoint: its step is validated again

    @property
    def best_path(self) -> Path:
        return self.run / "best.pt"

    def state(self) -> dict:
        """For the checkpoint extra (``val_state``)."""
        return {"best_miou": None if self.best_step is None else self.best_miou, "best_step": self.best_step,
                "bad": self.bad}

    def restore(self, state: dict | None, rows: list[dict]) -> None:
        """Continue from a checkpoint's ``val_state``, else from the val rows of ``metrics.jsonl`` (kept by the
        resume) and ``best.pt``."""
        if state and state.get("best_step") is not None:
            self.best_miou, self.best_step, self.bad = float(state["best_miou"]), int(state["best_step"]), int(state["bad"])
        else:
            for r in rows:
                if r.get("split") == "val" and "finalised" not in r:
                    self._count(float(r["miou"]), int(r["step"]))
        if self.best_path.is_file():  # a best.pt written after the checkpoint we resume from
            best = read_checkpoint(self.best_path)[2].get("best") or {}
            if best.get("miou") is not None and float(best["miou"]) > self.best_miou:
                self.best_miou, self.best_step = float(best["miou"]), int(best["step"])
                self._replay_step = self.best_step  # the resumed run reaches that step again: not a bad validation

    def _count(self, miou: float, step: int) -> bool:
        replay = self._replay_step is not None and step == self._replay_step
        if replay:  # the validation that wrote best.pt before the stop, run again from an older checkpoint
            self._replay_step = None
        improved = miou > self.best_miou or (replay and miou >= self.best_miou)
        if self.best_step is None or miou > self.best_miou + self.min_delta or replay:
            self.bad = 0
        else:
            self.bad += 1
        if improved:
            self.best_miou, self.best_step = miou, step
        return improved

    def record(self, row: dict, net, extra: dict, book, counts: bool = True) -> bool:
        """Log ``row`` (:func:`val_row`); save ``best.pt`` from ``net`` + ``extra`` when it is the best so far.

        ``counts=False`` (the end-of-run rows): the row may still become ``best.pt`` but does not move the
        early-stop count. Returns whether ``best.pt`` was written.
        """
        miou, step = float(row["miou"]), int(row["step"])
        if counts:
            improved = self._count(miou, step)
            self.stop = bool(self.patience) and self.bad >= self.patience
        else:
            improved = miou > self.best_miou
            if improved:
                self.best_miou, self.best_step = miou, step
        row = dict(row, best=improved)
        if self.write:
            book.log(row, tb_prefix="val/")
            if improved:
                best = {"step": step, "miou": miou, "labels": row["labels"]}
                if "finalised" in row:
                    best["finalised"] = row["finalised"]
                save_checkpoint(self.best_path, net, dict(extra, best=best, val_state=self.state()))
            self.draw(book.path)
        return improved

    def draw(self, metrics_jsonl: Path) -> None:
        """Redraw ``RUN/curve.png`` (a drawing failure never stops a run)."""
        from .curve import plot_curve

        try:
            plot_curve(metrics_jsonl, self.run / "curve.png", title=f"{self.run.name}")
        except Exception as exc:  # noqa: BLE001 - the picture is a by-product
            import sys

            print(f"train: {self.run / 'curve.png'} not drawn: {exc}", file=sys.stderr)

    def summary(self) -> dict:
        return {"best_step": self.best_step, "best_miou": None if self.best_step is None else self.best_miou,
                "best": str(self.best_path) if self.best_step is not None else None}
