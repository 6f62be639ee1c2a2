"""BEV heads: ``V (B, C, Z, Y, X)`` -> BEV logits ``(B, K, *grid.bev_shape_zx)`` (reference 2.5 and a decoder).

``linear`` (the paper's head, ``decoder: []``): mean over height -> ``(B, C, Z, X)`` -> conv ->
``(B, K, Z, X)`` -> bilinear x ``grid.bev_subdiv`` (align_corners=False).

``decoder`` (``decoder: [c0, c1, ...]``, the lite profile): height is folded into channels
(``(B, C * Y, Z, X)``: the head sees what lies at every height instead of its mean), a 1x1 conv
to ``c0`` and a 3x3 conv at voxel resolution, then for each further width ``ci`` a bilinear x2
upsampling and a 3x3 conv (BN + LeakyReLU after every conv), a 1x1 classifier at
``voxel / 2**(n-1)`` and bilinear upsampling by the remaining factor to the BEV grid. At the lite
grid with three widths the classifier runs at 0.30 m cells (1.19 m voxels, 0.149 m BEV cells), so
a 1.8 m wide car spans six classifier cells instead of one and a half.

``context: [w1, w2, ...]`` (with a decoder) adds a small U-Net at and below voxel resolution before the upsampling
stages: stride-2 3x3 convs to ``voxel * 2``, ``voxel * 4``, ... (widths w1, w2, ...), then coarse-to-fine each level
is upsampled bilinearly to the size of the finer one, projected by a 1x1 conv to its width, added to it, merged by
a 3x3 conv and added back as a residual (the merge's BN scale starts at 0, so the context starts as the identity). At the lite grid with two levels the coarsest cells are 4.76 m and the receptive field spans the
grid, so a far cell can take its class from the layout around it (roads continue, footprints lie behind facades).

The output is the BEV tensor view (z index 0 nearest the camera, x index 0 at the left edge):
no flip or transpose. Every resampling is bilinear with align_corners=False, so BEV cell ``j``'s
centre ``z_min + (j + 0.5) * bev_cell_m`` reads exactly that point of the voxel field (no
half-voxel shift) in both heads.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.grid import GridSpec
from .layers import conv_bn_act, kaiming_init

__all__ = ["BevHead"]


class BevHead(nn.Module):
    """``V (B, C, Z, Y, X)`` -> BEV logits ``(B, num_classes, Z_bev, X_bev)``.

    Args:
        grid: the voxel grid (``bev_subdiv`` must be divisible by ``2 ** (len(decoder) - 1)``).
        in_ch: C.
        num_classes: K.
        kernel_size: kernel of the classifier conv (linear head; the decoder's classifier is 1x1).
        decoder: widths of the decoder stages; empty = the linear head.
        context: widths of the BEV context levels below voxel resolution (needs a decoder).
    """

    def __init__(self, grid: GridSpec, in_ch: int, num_classes: int = 8, kernel_size: int = 1,
                 decoder: tuple[int, ...] = (), context: tuple[int, ...] = ()) -> None:
        super().__init__()
        self.grid = grid
        self.decoder_widths = tuple(int(c) for c in decoder)
        self.context_widths = tuple(int(c) for c in context)
        if self.context_widths and not self.decoder_widths:
            raise ValueError("bev_head.context needs a decoder")
        if self.decoder_widths:
            up = 2 ** (len(self.decoder_widths) - 1)
            if grid.bev_subdiv % up:
                raise ValueError(f"bev_head.decoder: {len(self.decoder_widths)} stages upsample x{up}, "
                                 f"which does not divide the grid's bev_subdiv {grid.bev_subdiv}")
            c0 = self.decoder_widths[0]
            self.fold = conv_bn_act(in_ch * grid.num_y, c0, 1)
            stages = [conv_bn_act(c0, c0, 3)]
            for prev, c in zip(self.decoder_widths[:-1], self.decoder_widths[1:]):
                stages.append(conv_bn_act(prev, c, 3))
            self.stages = nn.ModuleList(stages)
            widths = (c0,) + self.context_widths
            self.down = nn.ModuleList(conv_bn_act(a, b, 3, stride=2) for a, b in zip(widths[:-1], widths[1:]))
            self.lateral = nn.ModuleList(conv_bn_act(b, a, 1) for a, b in zip(widths[:-1], widths[1:]))
            self.merge = nn.ModuleList(conv_bn_act(a, a, 3) for a in widths[:-1])
            kaiming_init(self)
            for m in self.merge:  # residual merges start as the identity (ResNet's zero-gamma): a head without
                nn.init.zeros_(m[1].weight)  # context, or its checkpoint, is where training starts from
            self.classifier = nn.Conv2d(self.decoder_widths[-1], num_classes, 1, bias=True)
        else:
            self.classifier = nn.Conv2d(in_ch, num_classes, kernel_size, padding=kernel_size // 2, bias=True)
        nn.init.kaiming_normal_(self.classifier.weight, mode="fan_out", nonlinearity="linear")
        nn.init.zeros_(self.classifier.bias)

    def coarse(self, V: torch.Tensor) -> torch.Tensor:
        """Logits at the classifier's resolution ``(B, num_classes, Z * s, X * s)`` (s = 1 for the linear head)."""
        if not self.decoder_widths:
            return self.classifier(V.mean(dim=3))
        b, c, nz, ny, nx = V.shape
        x = self.fold(V.permute(0, 1, 3, 2, 4).reshape(b, c * ny, nz, nx))  # (B, c0, Z, X)
        x = self._context(self.stages[0](x))
        for stage in self.stages[1:]:
            x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)
            x = stage(x)
        return self.classifier(x)

    def _context(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, c0, Z, X)`` -> the same shape through the context levels (identity without them)."""
        levels = [x]
        for down in self.down:
            levels.append(down(levels[-1]))
        y = levels[-1]
        for i in reversed(range(len(self.down))):
            fine = levels[i]
            y = F.interpolate(y, size=fine.shape[-2:], mode="bilinear", align_corners=False)
            y = fine + self.merge[i](fine + self.lateral[i](y))
        return y

    def forward(self, V: torch.Tensor) -> torch.Tensor:
        logits = self.coarse(V)
        if tuple(logits.shape[-2:]) == tuple(self.grid.bev_shape_zx):
            return logits
        return F.interpolate(logits, size=self.grid.bev_shape_zx, mode="bilinear", align_corners=False)
