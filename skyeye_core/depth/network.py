"""The self-supervised depth network (skyeye-reference.md section 7.1).

``DepthNet`` = the SkyEye image encoder (torchvision backbone + neck + EfficientPS fusion,
:func:`skyeye_core.model.encoder.build_encoder`) + a Monodepth2-style decoder: three
upsampling stages (3x3 conv + ELU, nearest x2, [skip concat], 3x3 conv + ELU) from stride 8 to
full resolution, a 3x3 conv and a sigmoid per output scale. The sigmoid ``s`` is scaled to a
disparity in ``[1 / max_depth, 1 / min_depth]`` and depth = 1 / disparity (metres, because
the training poses are metric).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from ..model.encoder import Encoder, build_encoder
from .config import DepthConfig

__all__ = ["sigmoid_to_depth", "DepthDecoder", "DepthNet", "build_depth_net"]


def sigmoid_to_depth(sig: torch.Tensor, min_depth_m: float, max_depth_m: float) -> torch.Tensor:
    """Sigmoid output (any shape) -> depth in metres within [min_depth_m, max_depth_m]."""
    min_disp, max_disp = 1.0 / max_depth_m, 1.0 / min_depth_m
    return 1.0 / (min_disp + (max_disp - min_disp) * sig)


def _conv_elu(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.ReflectionPad2d(1), nn.Conv2d(cin, cout, 3), nn.ELU(inplace=True))


class DepthDecoder(nn.Module):
    """Stride-8 features -> sigmoid disparity maps.

    Args:
        in_channels: channels of the stride-8 input.
        channels: output channels of the three stages (strides 4, 2, 1).
        skip_channels: channels concatenated after each upsampling (strides 4, 2, 1); 0 = none.
        scales: output scales (0 full, 1 half, 2 quarter).
    Shapes: ``x (B, C, H/8, W/8)``, skips ``{4: (B, c4, H/4, W/4), 2: (B, c2, H/2, W/2)}`` ->
    ``{scale: (B, 1, H / 2^scale, W / 2^scale)}`` in (0, 1).
    """

    def __init__(self, in_channels: int, channels: tuple[int, int, int], skip_channels: tuple[int, int, int] = (0, 0, 0),
                 scales: tuple[int, ...] = (0, 1, 2)) -> None:
        super().__init__()
        self.scales = tuple(scales)
        self.pre = nn.ModuleList()
        self.post = nn.ModuleList()
        cin = in_channels
        for c, s in zip(channels, skip_channels):
            self.pre.append(_conv_elu(cin, c))
            self.post.append(_conv_elu(c + s, c))
            cin = c
        # stage k ends at stride 4, 2, 1 -> scale 2, 1, 0
        self.heads = nn.ModuleDict({str(2 - k): nn.Sequential(nn.ReflectionPad2d(1), nn.Conv2d(channels[k], 1, 3))
                                    for k in range(3) if (2 - k) in self.scales})

    def forward(self, x: torch.Tensor, skips: list[torch.Tensor | None] | None = None) -> dict[int, torch.Tensor]:
        skips = skips or [None, None, None]
        out: dict[int, torch.Tensor] = {}
        for k in range(3):
            x = F.interpolate(self.pre[k](x), scale_factor=2.0, mode="nearest")
            if skips[k] is not None:
                if skips[k].shape[-2:] != x.shape[-2:]:
                    x = F.interpolate(x, size=skips[k].shape[-2:], mode="nearest")
                x = torch.cat([x, skips[k]], dim=1)
            x = self.post[k](x)
            scale = 2 - k
            if str(scale) in self.heads:
                out[scale] = torch.sigmoid(self.heads[str(scale)](x))
        return out


class DepthNet(nn.Module):
    """RGB ``(B, 3, H, W)`` in [0, 1] -> ``{scale: sigmoid disparity (B, 1, H/2^s, W/2^s)}``.

    :meth:`depth` turns a sigmoid map into metres; :meth:`predict_depth` runs the full-scale
    output only.
    """

    def __init__(self, cfg: DepthConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder: Encoder = build_encoder(cfg.encoder)
        taps = self.encoder.tap_channels  # strides 2, 4, 8, 16, 32
        skip = (taps[1], taps[0], 0) if cfg.decoder.skips else (0, 0, 0)
        self.decoder = DepthDecoder(self.encoder.out_channels, cfg.decoder.channels, skip, cfg.decoder.scales)
        # start at a plausible depth everywhere: with the sigmoid at 0.5 every pixel would be ~2/max_disp
        # (0.2 m), every warp would leave the source views and the loss would have no gradient
        s0 = (1.0 / cfg.init_depth_m - 1.0 / cfg.max_depth_m) / (1.0 / cfg.min_depth_m - 1.0 / cfg.max_depth_m)
        with torch.no_grad():
            for head in self.decoder.heads.values():
                head[1].bias.fill_(math.log(s0 / (1.0 - s0)))

    def forward(self, image: torch.Tensor) -> dict[int, torch.Tensor]:
        taps = self.encoder.backbone_taps(image)
        fused, _ = self.encoder.fusion(self.encoder.neck(taps[8], taps[16], taps[32]))
        skips = [taps[4], taps[2], None] if self.cfg.decoder.skips else None
        return self.decoder(fused, skips)

    def depth(self, sig: torch.Tensor) -> torch.Tensor:
        """Sigmoid disparity -> depth in metres."""
        return sigmoid_to_depth(sig, self.cfg.min_depth_m, self.cfg.max_depth_m)

    @torch.no_grad()
    def predict_depth(self, image: torch.Tensor, out_hw: tuple[int, int] | None = None) -> torch.Tensor:
        """Depth (B, 1, H', W') metres of ``image`` (B, 3, H, W); ``out_hw`` resizes the disparity
        bilinearly before inverting it (default: the input size)."""
        sig = self.forward(image)[0]
        if out_hw is not None and tuple(sig.shape[-2:]) != tuple(out_hw):
            sig = F.interpolate(sig, size=tuple(out_hw), mode="bilinear", align_corners=False)
        return self.depth(sig)


def build_depth_net(cfg: DepthConfig) -> DepthNet:
    """The depth network of a profile."""
    return DepthNet(cfg)
