"""BEV head: mean over height, conv, bilinear upsampling to the BEV grid (reference 2.5).

``V (B, C, Z, Y, X)`` -> mean over Y -> ``(B, C, Z, X)`` -> conv -> ``(B, K, Z, X)`` -> bilinear
x ``grid.bev_subdiv`` (align_corners=False) -> ``(B, K, *grid.bev_shape_zx)``.

The output is already the BEV tensor view (z index 0 nearest the camera, x index 0 at the left
edge): no flip or transpose (the official code's sideways 768 x 704 layout is a storage choice
of its labels). With voxel centres on integer voxel indices and align_corners=False, BEV cell
``j``'s centre ``z_min + (j + 0.5) * bev_cell_m`` reads exactly that point of the voxel field
(no half-voxel shift).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.grid import GridSpec

__all__ = ["BevHead"]


class BevHead(nn.Module):
    """``V (B, C, Z, Y, X)`` -> BEV logits ``(B, num_classes, Z_bev, X_bev)``."""

    def __init__(self, grid: GridSpec, in_ch: int, num_classes: int = 8, kernel_size: int = 1) -> None:
        super().__init__()
        self.grid = grid
        self.classifier = nn.Conv2d(in_ch, num_classes, kernel_size, padding=kernel_size // 2, bias=True)
        nn.init.kaiming_normal_(self.classifier.weight, mode="fan_out", nonlinearity="linear")
        nn.init.zeros_(self.classifier.bias)

    def coarse(self, V: torch.Tensor) -> torch.Tensor:
        """Logits at voxel resolution ``(B, num_classes, Z, X)``."""
        return self.classifier(V.mean(dim=3))

    def forward(self, V: torch.Tensor) -> torch.Tensor:
        logits = self.coarse(V)
        if self.grid.bev_subdiv == 1:
            return logits
        return F.interpolate(logits, size=self.grid.bev_shape_zx, mode="bilinear", align_corners=False)
