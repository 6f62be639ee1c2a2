"""The validation of a training run: one mIoU on a fixed set of frames of the ``--val`` extracts.

* Explicit stage: BEV mIoU of the BEV head (argmax of ``bev_logits`` through
  :class:`~skyeye_core.evaluate.predictors.TorchBevPredictor`, scored by
  :class:`~skyeye_core.evaluate.BevMetrics`, the project's one BEV metric) on the selection labels:
  ``pseudolabels/`` (``pseudo``) or ``bev_gt/`` (``gt``). When the selection is ``pseudo`` and the
  frames also have ``bev_gt/``, the GT mIoU of the same predictions is reported as ``miou_gt`` (logged,
  never used to select).
* Implicit stage: FV mIoU of the FV head on frame t0 (the unwarped grid) against ``fv_semantic/``
  (10 FV classes, :class:`~skyeye_core.evaluate.confusion.ConfusionMeter`), predicted at
  1/``fv_loss_stride`` of the model's image size with the labels sampled at pixel centres.

Frames: every frame of the val extracts with the selection label, at most ``val_frames`` in all, spread
evenly (each extract gets its share by size). The network runs in eval mode, without gradients and in fp32
(a ``bf16_3d`` run's autocast of the 3-D refinement is lifted for the validation, so the score is the one
``skyeye evaluate`` and the exported model give), and is put back into the mode it was in.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..classes import FV_CLASSES
from ..data.extract import Extract
from ..errors import InputError
from ..evaluate.bev_metrics import BevMetrics
from ..evaluate.confusion import ConfusionMeter
from ..evaluate.predictors import TorchBevPredictor, prepare_frame
from .dataset import sample_labels

__all__ = ["ValSet", "selection_labels", "spread_frames"]

_KIND = {"pseudo": "pseudolabels", "gt": "bev_gt", "fv": "fv_semantic"}


def selection_labels(stage: str, train_labels: str | None, val_labels: str) -> str:
    """The labels that select ``best.pt``: ``fv`` (implicit), else ``pseudo`` or ``gt``.

    Raises:
        InputError: a ``--labels pseudo`` run asked to select on BEV ground truth.
    """
    if stage == "implicit":
        return "fv"
    chosen = train_labels if val_labels == "auto" else val_labels
    if train_labels == "pseudo" and chosen == "gt":
        raise InputError("val_labels gt: a --labels pseudo run is the model made without BEV ground truth; its "
                         "checkpoint may not be selected on bev_gt/ (use val_labels pseudo or auto; miou_gt is "
                         "logged anyway)")
    return chosen


def spread_frames(counts: list[int], total: int) -> list[np.ndarray]:
    """Positions ``0..n-1`` to take from each of several lists of ``counts[i]`` items, at most ``total`` in all,
    spread evenly over each list; every non-empty list gets at least one."""
    n_all = sum(counts)
    out = []
    for n in counts:
        k = n if n_all <= total else max(1, int(round(total * n / n_all)))
        k = min(k, n)
        out.append(np.unique(np.linspace(0, n - 1, k).round().astype(int)) if k else np.zeros(0, int))
    return out


@contextmanager
def _fp32(net):
    """Lift :func:`~skyeye_core.train.runtime.autocast_refine` (an instance ``forward`` of ``net.refine``) for a while."""
    refine = getattr(net, "refine", None)
    override = refine.__dict__.pop("forward", None) if refine is not None else None
    try:
        yield
    finally:
        if override is not None:
            refine.forward = override


@dataclass(frozen=True)
class _Frame:
    extract: int
    index: int


class ValSet:
    """The fixed validation frames of a run.

    Args:
        dirs: val extract directories.
        labels: ``pseudo``, ``gt`` or ``fv`` (see :func:`selection_labels`).
        max_frames: ``val_frames``.
        grid: the model's grid (an extract with another BEV grid is an error).
        fv_stride: implicit stage: FV predictions at 1/stride of the model's image size.
    Raises:
        InputError: a missing extract, another grid, or no frame with the selection label (naming the command
            that makes it).
    """

    def __init__(self, dirs, labels: str, max_frames: int, grid, fv_stride: int = 1) -> None:
        self.dirs = [Path(d) for d in dirs]
        self.labels, self.fv_stride = labels, int(fv_stride)
        self.extracts = [Extract(d) for d in self.dirs]
        kind = _KIND[labels]
        per: list[list[int]] = []
        for ex in self.extracts:
            if labels != "fv" and ex.grid != grid:
                raise InputError(f"--val {ex.root}/manifest.json: BEV grid {ex.grid} differs from the profile's grid "
                                 f"{grid}; extract the val drive with the profile's grid")
            per.append([f.index for f in ex.frames if ex.path(kind, f.index).is_file()])
        if not any(per):
            hint = {"pseudolabels": "make them with `skyeye pseudolabel DIR` (a --labels pseudo run is validated on "
                                    "pseudolabels, never on bev_gt/)",
                    "bev_gt": "it comes from `skyeye extract` of a bag with the BEV ground-truth topic",
                    "fv_semantic": "the implicit stage is validated on FV labels of the val frames"}[kind]
            raise InputError(f"--val {', '.join(map(str, self.dirs))}: no {kind}/; {hint}")
        pick = spread_frames([len(p) for p in per], max_frames)
        self.frames = [_Frame(e, per[e][j]) for e in range(len(per)) for j in pick[e]]

    def __len__(self) -> int:
        return len(self.frames)

    def describe(self) -> dict:
        """``{"dirs", "labels", "frames"}`` for ``RUN/config.yaml``."""
        return {"dirs": [str(d) for d in self.dirs], "labels": self.labels, "frames": len(self.frames)}

    @torch.no_grad()
    def run(self, net, device: str | torch.device = "cpu") -> dict:
        """Score ``net`` (a SkyEyeNet; left in its previous train/eval mode).

        Returns:
            ``{"miou", "per_class": {name: IoU %}, "labels", "frames", "val_s"}`` plus ``"miou_gt"``,
            ``"per_class_gt"`` (explicit stage, selection on pseudolabels, frames with ``bev_gt/``).
        """
        was_training = net.training
        t0 = time.perf_counter()
        try:
            with _fp32(net):
                out = self._fv(net, device) if self.labels == "fv" else self._bev(net, device)
        finally:
            net.train(was_training)
        out["val_s"] = round(time.perf_counter() - t0, 3)
        return out

    def _bev(self, net, device) -> dict:
        pred = TorchBevPredictor(net, name="val", device=str(device))  # puts net in eval mode
        sel, gt = BevMetrics(), BevMetrics()
        for fr in self.frames:
            ex = self.extracts[fr.extract]
            p = pred.predict(ex.rgb(fr.index), ex.K_of(fr.index))
            lab = ex.pseudolabel(fr.index) if self.labels == "pseudo" else ex.bev_gt(fr.index)
            if lab is None or lab.shape != p.shape:
                raise InputError(f"{ex.path(_KIND[self.labels], fr.index)}: expected a {p.shape} BEV label map, "
                                 f"got {None if lab is None else lab.shape}")
            sel.update(p, lab)
            if self.labels == "pseudo" and ex.path("bev_gt", fr.index).is_file():
                g = ex.bev_gt(fr.index)
                if g is not None and g.shape == p.shape:
                    gt.update(p, g)
        r = sel.result()
        out = {"miou": r["miou"], "per_class": r["per_class"], "labels": self.labels, "frames": r["frames"]}
        if gt.frames:
            rg = gt.result()
            out.update(miou_gt=rg["miou"], per_class_gt=rg["per_class"], frames_gt=rg["frames"])
        return out

    def _fv(self, net, device) -> dict:
        net.eval()
        w, h = net.cfg.image_wh
        hw = (h // self.fv_stride, w // self.fv_stride)
        meter = ConfusionMeter(len(FV_CLASSES))
        for fr in self.frames:
            ex = self.extracts[fr.extract]
            img, K = prepare_frame(ex.rgb(fr.index), ex.K_of(fr.index), (w, h))
            x = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1)[None].to(device, torch.float32) / 255.0
            k = torch.as_tensor(K, dtype=torch.float32, device=device)[None]
            logits = net(x, k, heads=("fv",), fv_size=hw).fv_logits
            meter.update(sample_labels(ex.fv_semantic(fr.index), hw), logits[0].argmax(dim=0).cpu().numpy())
        d = meter.to_dict(FV_CLASSES)
        return {"miou": d["miou"], "per_class": d["iou"], "labels": "fv", "frames": len(self.frames)}
