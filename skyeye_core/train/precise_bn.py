"""The end of a completed run: precise BatchNorm statistics and logit adjustment (:func:`finalise_run`).

``finalise_run(ckpt, extract_dirs, stage)`` re-estimates every BatchNorm's running statistics of a checkpoint from
``num_images`` training images spread evenly over the extracts (no augmentation, no labels needed; see
:func:`skyeye_core.model.skyeye.recalibrate_batchnorm`), adjusts the BEV classifier once for the class-weighted
loss, and writes the checkpoint back atomically. Optimizer and RNG state are untouched. The trainer calls it when a
run completes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..data.extract import Extract
from ..model.checkpoint import load_checkpoint, save_checkpoint
from ..model.skyeye import recalibrate_batchnorm

__all__ = ["calibration_batches", "finalise_run"]


def calibration_batches(extract_dirs, image_wh: tuple[int, int], num_images: int = 64, batch_size: int = 4):
    """Yield ``(image (B, 3, H, W) float in [0, 1], K (B, 3, 3))`` from frames spread evenly over the extracts.

    Images of another size than ``image_wh`` are resized (bilinear) with their intrinsics scaled.
    """
    import cv2

    from ..geometry.camera import resize_intrinsics

    items = []
    exs = [Extract(d) for d in extract_dirs]
    total = sum(len(e.frames) for e in exs)
    per = [max(1, round(num_images * len(e.frames) / max(total, 1))) for e in exs]
    for ex, n in zip(exs, per):
        for i in np.linspace(0, len(ex.frames) - 1, n).round().astype(int):
            rgb = ex.rgb(int(i))
            K = np.asarray(ex.K_of(int(i)), np.float64)
            h, w = rgb.shape[:2]
            if (w, h) != tuple(image_wh):
                rgb = cv2.resize(rgb, tuple(image_wh), interpolation=cv2.INTER_LINEAR)
                K = resize_intrinsics(K, (w, h), tuple(image_wh))
            items.append((rgb, K))
    for s in range(0, len(items) - 1, batch_size):
        chunk = items[s:s + batch_size]
        if len(chunk) < 2:
            break
        img = torch.from_numpy(np.stack([c[0] for c in chunk])).permute(0, 3, 1, 2).float() / 255.0
        yield img, torch.from_numpy(np.stack([c[1] for c in chunk]).astype(np.float32))


def finalise_run(ckpt: str | Path, extract_dirs, stage: str, num_images: int = 64, batch_size: int = 4) -> Path:
    """What a completed run gets before it is exported: precise BN statistics and, for the explicit stage, logit
    adjustment of the BEV classifier for the class-weighted loss.

    Logit adjustment: the weighted cross-entropy's optimum is ``p(c) ~ w_c q(c)`` (``q`` the true class posterior),
    so a short run's argmax favours heavily weighted classes (terrain over road everywhere). Subtracting
    ``log w_c`` from the classifier's bias recovers ``argmax q``; measured on the val seed (15) after 500 steps
    (``--labels gt``): mIoU 3.4 -> 9.4. Done once per checkpoint (``extra["logit_adjusted"]``); statistics are
    recomputed from the final weights every time (idempotent).
    """
    from ..classes import BEV_CLASS_WEIGHTS

    net, extra = load_checkpoint(ckpt)
    recalibrate_batchnorm(net, calibration_batches(extract_dirs, net.cfg.image_wh, num_images, batch_size))
    extra = dict(extra)
    extra["bn_recalibrated"] = {"images": int(num_images), "batch_size": int(batch_size)}
    if stage == "explicit" and not extra.get("logit_adjusted"):
        with torch.no_grad():
            bias = net.bev_head.classifier.bias
            bias -= torch.log(torch.tensor(BEV_CLASS_WEIGHTS, dtype=bias.dtype, device=bias.device))
        extra["logit_adjusted"] = True
    return save_checkpoint(ckpt, net, extra)
