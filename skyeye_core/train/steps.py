"""The forward + loss of one batch for each stage.

Stage 1 (implicit): ``V0 = lift(image of t0)`` once; every window frame i renders FV logits
from V0 moved by ``T_cami_cam0`` (``fv_render = direct``: one lookup of V0 at frame i's frustum
points; ``warp``: :func:`~skyeye_core.model.warp.warp_voxels` then the FV head) at
1/``fv_loss_stride`` of the image size; ``L = sum_i w_i L_i / n`` with the OHEM-weighted CE of
frame i's FV labels (reference 3.3, FV class weights). No BEV head, no BEV labels.

Stage 2 (explicit): ``V0 -> BEV logits``, OHEM-weighted CE on the labelled cells with the BEV
class weights (reference section 4).

:class:`StageModel` holds the network and runs the stage's forward, so DistributedDataParallel
wraps one module whose forward produces every logit of the loss.
"""

from __future__ import annotations

import torch
from torch import nn

from ..classes import BEV_CLASS_WEIGHTS, FV_CLASS_WEIGHTS
from ..model.warp import warp_voxels
from .config import TrainConfig
from .losses import ohem_cross_entropy

__all__ = ["StageModel", "stage_loss", "FV_WEIGHTS", "BEV_WEIGHTS"]

FV_WEIGHTS = torch.tensor(FV_CLASS_WEIGHTS, dtype=torch.float32)
BEV_WEIGHTS = torch.tensor(BEV_CLASS_WEIGHTS, dtype=torch.float32)


class StageModel(nn.Module):
    """``forward(batch) -> logits`` of one stage: ``(B, S, 10, h, w)`` FV logits (implicit) or
    ``(B, 8, Z, X)`` BEV logits (explicit). The head a stage does not use is frozen by the trainer."""

    def __init__(self, net: nn.Module, stage: str, fv_render: str = "direct") -> None:
        super().__init__()
        self.net, self.stage, self.fv_render = net, stage, fv_render

    def forward(self, image: torch.Tensor, K: torch.Tensor, T_cami_cam0: torch.Tensor | None = None,
                fv_hw: tuple[int, int] | None = None) -> torch.Tensor:
        net = self.net
        lifted = net.lift(image, K)
        if self.stage == "explicit":
            return net.bev_logits(lifted.voxels)
        if self.fv_render == "direct":
            return net.fv_logits_moved(lifted.voxels, lifted, T_cami_cam0, out_hw=fv_hw)
        return torch.stack([net.fv_logits(warp_voxels(lifted.voxels, T_cami_cam0[:, i], net.grid,
                                                      pivot=net.cfg.geometry.warp_pivot), lifted, out_hw=fv_hw)
                            for i in range(T_cami_cam0.shape[1])], dim=1)


def stage_loss(model: nn.Module, batch: dict, cfg: TrainConfig, stage: str) -> torch.Tensor:
    """Loss of one batch (``image (B, 3, H, W)``, ``K (B, 3, 3)``; implicit: ``fv (B, S, h, w)``,
    ``T_cami_cam0 (B, S, 4, 4)``, ``weights (B, S)``; explicit: ``bev (B, Z, X)``, 255 = unlabelled)."""
    if stage == "explicit":
        logits = model(batch["image"], batch["K"])
        return ohem_cross_entropy(logits, batch["bev"], BEV_WEIGHTS, cfg.ohem, cfg.ohem_count_ignored)
    fv = batch["fv"]
    b, s, h, w = fv.shape
    logits = model(batch["image"], batch["K"], batch["T_cami_cam0"], (h, w))  # (B, S, 10, h, w)
    per = ohem_cross_entropy(logits.reshape(b * s, *logits.shape[2:]), fv.reshape(b * s, h, w), FV_WEIGHTS,
                             cfg.ohem, cfg.ohem_count_ignored, per_sample=True).view(b, s)
    return (per * batch["weights"]).sum(dim=1).mean() / len(cfg.implicit_weights)
