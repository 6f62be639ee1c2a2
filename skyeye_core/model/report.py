"""``skyeye model-report``: parameter and MAC counts of a profile at an input size.

MACs are counted exactly with ``torch.utils.flop_counter.FlopCounterMode`` over one forward
pass of the deployed path (image -> BEV logits, the exported graph) and reported as
``FLOPs / 2``. The counter covers convolutions and matrix products; grid_sample, softmax and
elementwise ops are not MACs and are not counted (the paper's 219.94 GMAC uses the same notion).
"""

from __future__ import annotations

import torch

from .config import ModelConfig, default_intrinsics, load_profile
from .skyeye import SkyEyeNet

__all__ = ["PAPER_PARAMS_M", "PAPER_GMAC", "count_macs", "model_report"]

PAPER_PARAMS_M = 14.60  # supplementary Table S.1, at 1408 x 384
PAPER_GMAC = 219.94


@torch.no_grad()
def count_macs(net: SkyEyeNet, image_wh: tuple[int, int], heads: tuple[str, ...] = ("bev",)) -> int:
    """MACs of one forward pass of ``net`` on a ``(1, 3, H, W)`` image with the given heads."""
    from torch.utils.flop_counter import FlopCounterMode

    w, h = image_wh
    image = torch.rand(1, 3, h, w)
    K = torch.tensor(default_intrinsics((w, h)), dtype=torch.float32)[None]
    net.eval()
    with FlopCounterMode(display=False) as counter:
        net(image, K, heads=heads)
    return int(counter.get_total_flops()) // 2


def model_report(profile: str | ModelConfig, image_wh: tuple[int, int] | None = None, with_fv: bool = False) -> dict:
    """``{"params_m", "gmac", "voxels", "bev_shape", ...}`` of a profile at ``image_wh`` (default its own).

    ``gmac`` counts the deployed BEV path; ``with_fv`` adds ``gmac_with_fv`` (both heads, as in training).
    """
    cfg = load_profile(profile) if isinstance(profile, str) else profile
    wh = tuple(image_wh or cfg.image_wh)
    torch.manual_seed(0)
    net = SkyEyeNet(cfg)
    params = sum(p.numel() for p in net.parameters())
    report = {
        "profile": cfg.name,
        "image_wh": list(wh),
        "params_m": round(params / 1e6, 4),
        "gmac": round(count_macs(net, wh) / 1e9, 4),
        "voxels": cfg.grid.num_voxels,
        "voxel_shape_zyx": list(cfg.grid.voxel_shape_zyx),
        "bev_shape": list(cfg.grid.bev_shape_zx),
        "paper": {"params_m": PAPER_PARAMS_M, "gmac": PAPER_GMAC, "image_wh": [1408, 384]},
    }
    if with_fv:
        report["gmac_with_fv"] = round(count_macs(net, wh, ("fv", "bev")) / 1e9, 4)
    return report
