"""Losses of both stages: class-weighted cross-entropy with online hard example mining (OHEM).

Per image (skyeye-reference.md 3.3): every labelled pixel's loss is ``w[target] * CE``; the
``ohem`` fraction with the largest loss is kept and averaged; images are averaged over the batch.
The official code ranks *all* H x W pixels (ignored ones with loss 0), which dilutes sparse
pseudolabels (bug 13); by default here only labelled pixels take part (``count_ignored=False``:
k = ceil(ohem * labelled pixels)). An image without a labelled pixel contributes 0.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from ..classes import IGNORE_ID

__all__ = ["ohem_cross_entropy", "implicit_step_weights"]


def ohem_cross_entropy(logits: torch.Tensor, target: torch.Tensor, class_weights: torch.Tensor | None,
                       ohem: float = 0.25, count_ignored: bool = False, ignore_index: int = IGNORE_ID,
                       per_sample: bool = False) -> torch.Tensor:
    """Scalar loss (``per_sample``: the ``(B,)`` per-image losses) of ``logits (B, C, H, W)`` against ``target (B, H, W)`` long (``ignore_index`` = none).

    Args:
        class_weights: ``(C,)`` per-class weights (None = 1).
        ohem: fraction kept per image (1.0 = mean over labelled pixels).
        count_ignored: rank all pixels with ignored ones at 0 (the official code).
    """
    b = logits.shape[0]
    w = class_weights.to(logits.device, torch.float32) if class_weights is not None else None
    per_px = F.cross_entropy(logits.float(), target, weight=w, ignore_index=ignore_index, reduction="none")
    per_px = per_px.reshape(b, -1)  # ignored pixels are 0
    valid = (target != ignore_index).reshape(b, -1)
    n_valid = valid.sum(dim=1)
    losses = []
    for i in range(b):
        n = per_px.shape[1] if count_ignored else int(n_valid[i])
        if int(n_valid[i]) == 0 or n == 0:
            losses.append(per_px[i].sum() * 0.0)
            continue
        k = max(1, int(math.ceil(ohem * n)))
        row = per_px[i] if count_ignored else per_px[i][valid[i]]
        top = row if k >= row.numel() else torch.topk(row, k, sorted=False).values
        losses.append(top.mean())
    out = torch.stack(losses)
    return out if per_sample else out.mean()


def implicit_step_weights(n: int) -> list[float]:
    """``linspace(1, 0.2, n)`` (reference 3.3: 1, 0.84, 0.68, 0.52, 0.36, 0.2 for n = 6)."""
    if n == 1:
        return [1.0]
    return [1.0 - 0.8 * i / (n - 1) for i in range(n)]
