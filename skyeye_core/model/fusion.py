"""Multi-scale fusion of the backbone features into one stride-8 map (reference section 2.2).

The paper feeds EfficientNet-B3 into 6 BiFPN cells (160 ch, P3..P7) and fuses P3..P6 with the
EfficientPS semantic-head blocks. Here a light FPN neck (1x1 laterals + one top-down pass +
a stride-2 separable conv for P6) replaces the BiFPN (documented in docs/model.md); the
fusion itself follows the reference: DPC on P6 and P5, box blocks on P4 and P3, the top-down
path ``t = pre0(P5' + up(P6'))``, ``P4' = box(P4) + up(t)``, ``P3' = box(P3) + up(pre1(P4'))``,
everything upsampled bilinearly (align_corners=False) to P3 size and concatenated
(``feat_wide``), then a 1x1 conv with bias (``feat_fused``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .layers import SeparableConv, conv_bn_act

__all__ = ["DPC", "BoxBlock", "FPNNeck", "MultiScaleFusion"]


def _up(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """Bilinear resize of ``x`` to the spatial size of ``like`` (align_corners=False)."""
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)


class DPC(nn.Module):
    """Dense prediction cell (EfficientPS): ``(B, in_ch, H, W) -> (B, out_ch, H, W)``.

    A separable conv with dilation (1, 6) gives x; from x three separable convs with dilations
    (1, 1), (6, 21), (18, 15), and (6, 3) after the (18, 15) branch; the five maps are
    concatenated and reduced by a 1x1 conv + BN + LeakyReLU.
    """

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.first = SeparableConv(in_ch, in_ch, (1, 6))
        self.b1 = SeparableConv(in_ch, in_ch, (1, 1))
        self.b2 = SeparableConv(in_ch, in_ch, (6, 21))
        self.b3 = SeparableConv(in_ch, in_ch, (18, 15))
        self.b4 = SeparableConv(in_ch, in_ch, (6, 3))
        self.out = conv_bn_act(5 * in_ch, out_ch, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.first(x)
        b3 = self.b3(x)
        return self.out(torch.cat([x, self.b1(x), self.b2(x), b3, self.b4(b3)], dim=1))


class BoxBlock(nn.Sequential):
    """Two separable 3x3 convs (dilation 1), each with BN + LeakyReLU: ``(B, in, H, W) -> (B, out, H, W)``."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__(SeparableConv(in_ch, out_ch), SeparableConv(out_ch, out_ch))


class FPNNeck(nn.Module):
    """Backbone taps (strides 8, 16, 32) -> P3..P6 with ``channels`` each (strides 8..64).

    ``P5 = lat5(C5)``, ``P4 = smooth(lat4(C4) + up(P5))``, ``P3 = smooth(lat3(C3) + up(P4))``,
    ``P6 = stride-2 separable conv of P5``.
    """

    def __init__(self, in_channels: tuple[int, int, int], channels: int) -> None:
        super().__init__()
        self.lat = nn.ModuleList(
            [nn.Sequential(nn.Conv2d(c, channels, 1, bias=False), nn.BatchNorm2d(channels)) for c in in_channels]
        )
        self.smooth4 = SeparableConv(channels, channels)
        self.smooth3 = SeparableConv(channels, channels)
        self.down6 = SeparableConv(channels, channels, stride=2)

    def forward(self, c3: torch.Tensor, c4: torch.Tensor, c5: torch.Tensor) -> list[torch.Tensor]:
        p5 = self.lat[2](c5)
        p4 = self.smooth4(self.lat[1](c4) + _up(p5, c4))
        p3 = self.smooth3(self.lat[0](c3) + _up(p4, c3))
        return [p3, p4, p5, self.down6(p5)]


class MultiScaleFusion(nn.Module):
    """EfficientPS-style fusion of P3..P6 into ``feat_wide`` and ``feat_fused`` at P3 size.

    Args:
        in_ch: channels of each P level.
        ch: channels of each fused level (``feat_wide`` has ``4 * ch``).
        out_ch: channels of ``feat_fused``.
        use_dpc: DPC blocks on P5/P6 (else box blocks).
    Shapes: P3 ``(B, in_ch, H/8, W/8)`` ... -> ``(feat_fused (B, out_ch, H/8, W/8), feat_wide (B, 4 ch, H/8, W/8))``.
    """

    def __init__(self, in_ch: int, ch: int, out_ch: int, use_dpc: bool = True) -> None:
        super().__init__()
        deep = DPC if use_dpc else BoxBlock
        self.p6 = deep(in_ch, ch)
        self.p5 = deep(in_ch, ch)
        self.p4 = BoxBlock(in_ch, ch)
        self.p3 = BoxBlock(in_ch, ch)
        self.pre0 = BoxBlock(ch, ch)
        self.pre1 = BoxBlock(ch, ch)
        self.fuse = nn.Conv2d(4 * ch, out_ch, 1, bias=True)

    def forward(self, levels: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        p3, p4, p5, p6 = levels
        q6 = self.p6(p6)
        t = self.pre0(self.p5(p5) + _up(q6, p5))
        q4 = self.p4(p4) + _up(t, p4)
        q3 = self.p3(p3) + _up(self.pre1(q4), p3)
        wide = torch.cat([q3, _up(q4, q3), _up(t, q3), _up(q6, q3)], dim=1)
        return self.fuse(wide), wide
