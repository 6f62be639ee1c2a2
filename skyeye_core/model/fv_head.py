"""FV head: resample the voxel grid into the camera frustum, mean over depth, 1x1 conv (reference 2.4).

The frustum has one ray per feature pixel centre ``(u, v)`` (the pixels of ``K_feat``) and
``depth_samples`` points per ray at z-depths ``z_min + (k + 0.5) * dz``, ``dz = z_range / D``
(the official code samples k voxel units from z = 0 and offsets the frustum y by 0.2 m; here
every point is the exact back-projection ``z K^-1 (u, v, 1)``). Each point is taken to the grid
frame (``R_cam_grid^T``), trilinearly sampled from ``V`` (zeros outside the grid), the depth
axis is averaged, a 1x1 conv gives class logits, and bilinear upsampling (align_corners=False)
brings them to the label size.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.grid import GridSpec
from .sampling import grid_metres_to_unit

__all__ = ["FvHead", "frustum_points"]


def frustum_points(K_feat: torch.Tensor, feat_hw: tuple[int, int], depths_m: torch.Tensor) -> torch.Tensor:
    """Camera-frame points of the frustum: ``(B, D, Hf, Wf, 3)`` metres.

    Args:
        K_feat: ``(B, 3, 3)`` intrinsics of the feature map.
        feat_hw: ``(Hf, Wf)``.
        depths_m: ``(D,)`` z-depths of the samples along each ray.
    """
    hf, wf = feat_hw
    dt, dev = K_feat.dtype, K_feat.device
    v, u = torch.meshgrid(torch.arange(hf, dtype=dt, device=dev), torch.arange(wf, dtype=dt, device=dev), indexing="ij")
    pix = torch.stack([u, v, torch.ones_like(u)], dim=-1).reshape(1, -1, 3)  # (1, HW, 3)
    rays = pix @ torch.linalg.inv(K_feat).transpose(1, 2)  # (B, HW, 3), z = 1
    pts = rays.unsqueeze(1) * depths_m.to(dt).view(1, -1, 1, 1)  # (B, D, HW, 3)
    return pts.view(K_feat.shape[0], -1, hf, wf, 3)


class FvHead(nn.Module):
    """``V (B, C, Z, Y, X)`` -> FV logits ``(B, num_classes, H, W)``.

    Args:
        grid: the voxel grid of ``V``.
        in_ch: C.
        num_classes: FV classes (10).
        depth_samples: points per ray (paper: 88 = grid.num_z).
    """

    def __init__(self, grid: GridSpec, in_ch: int, num_classes: int = 10, depth_samples: int | None = None) -> None:
        super().__init__()
        self.grid = grid
        n = int(depth_samples or grid.num_z)
        dz = (grid.z_max_m - grid.z_min_m) / n
        self.register_buffer("depths_m", grid.z_min_m + (torch.arange(n, dtype=torch.float32) + 0.5) * dz,
                             persistent=False)
        self.classifier = nn.Conv2d(in_ch, num_classes, 1, bias=True)
        nn.init.kaiming_normal_(self.classifier.weight, mode="fan_out", nonlinearity="linear")
        nn.init.zeros_(self.classifier.bias)

    def frustum(self, V: torch.Tensor, K_feat: torch.Tensor, feat_hw: tuple[int, int],
                R_cam_grid: torch.Tensor | None = None) -> torch.Tensor:
        """The "perspective distortion": ``(B, C, D, Hf, Wf)`` samples of ``V`` along each ray."""
        pts = frustum_points(K_feat.to(V.dtype), feat_hw, self.depths_m)
        if R_cam_grid is not None:  # grid = R^T cam; row vectors: p_grid = p_cam @ R
            b = pts.shape[0]
            pts = (pts.reshape(b, -1, 3) @ R_cam_grid.to(V.dtype)).view(pts.shape)
        return F.grid_sample(V, grid_metres_to_unit(pts, self.grid), mode="bilinear", padding_mode="zeros",
                             align_corners=False)

    def features(self, V: torch.Tensor, K_feat: torch.Tensor, feat_hw: tuple[int, int],
                 R_cam_grid: torch.Tensor | None = None) -> torch.Tensor:
        """Depth-flattened frustum features ``(B, C, Hf, Wf)``."""
        return self.frustum(V, K_feat, feat_hw, R_cam_grid).mean(dim=2)

    def render_moved(self, V0: torch.Tensor, K_feat: torch.Tensor, feat_hw: tuple[int, int],
                     T_cam0_cami: torch.Tensor, out_hw: tuple[int, int] | None = None,
                     R_cam_grid: torch.Tensor | None = None) -> torch.Tensor:
        """FV logits of S other cameras rendered straight from frame 0's grid (stage 1, one interpolation).

        Each frustum point of camera i is carried into camera 0 (``T_cam0_cami``) and sampled from
        ``V0``: the same point ``warp_voxels`` + :meth:`forward` reads, without resampling the grid
        first (one trilinear lookup instead of two; all S cameras in one grid_sample). The 1x1
        classifier is applied to the voxels before sampling (exact: it is linear and commutes with
        the depth mean), so the lookup carries num_classes channels instead of C.

        Args:
            V0: ``(B, C, Z, Y, X)`` voxels of frame 0.
            K_feat: ``(B, 3, 3)`` feature-level intrinsics (same camera in every frame).
            T_cam0_cami: ``(B, S, 4, 4)`` transforms carrying camera-i points into camera 0 (metres).
            out_hw: label size (None: feature size).
            R_cam_grid: optional ``(B, 3, 3)`` camera-from-grid rotation.
        Returns:
            ``(B, S, num_classes, *out_hw)``.
        """
        b, s = T_cam0_cami.shape[:2]
        pts = frustum_points(K_feat.to(V0.dtype), feat_hw, self.depths_m)  # (B, D, Hf, Wf, 3)
        d, hf, wf = pts.shape[1:4]
        T = T_cam0_cami.to(V0.dtype)
        flat = pts.reshape(b, 1, -1, 3)
        moved = flat @ T[:, :, :3, :3].transpose(-1, -2) + T[:, :, None, :3, 3]  # (B, S, N, 3) camera-0 points
        if R_cam_grid is not None:
            moved = moved @ R_cam_grid.to(V0.dtype)[:, None]
        grid = grid_metres_to_unit(moved, self.grid).view(b, s * d, hf, wf, 3)
        # The classifier is linear and the depth mean commutes with it: classify the voxels first
        # (C -> num_classes channels, 3x less to sample and back-propagate), add the bias after the mean.
        w = self.classifier.weight
        V_cls = F.conv3d(V0, w.view(*w.shape[:2], 1, 1, 1).to(V0.dtype))
        sampled = F.grid_sample(V_cls, grid.to(V_cls.dtype), mode="bilinear", padding_mode="zeros", align_corners=False)
        logits = sampled.view(b, -1, s, d, hf, wf).mean(dim=3)  # (B, K, S, Hf, Wf)
        logits = logits.transpose(1, 2).reshape(b * s, -1, hf, wf) + self.classifier.bias.view(1, -1, 1, 1)
        if out_hw is not None and tuple(out_hw) != tuple(logits.shape[-2:]):
            logits = F.interpolate(logits, size=tuple(out_hw), mode="bilinear", align_corners=False)
        return logits.view(b, s, *logits.shape[1:])

    def forward(self, V: torch.Tensor, K_feat: torch.Tensor, feat_hw: tuple[int, int],
                out_hw: tuple[int, int] | None = None, R_cam_grid: torch.Tensor | None = None) -> torch.Tensor:
        """FV logits ``(B, num_classes, *out_hw)`` (``out_hw`` None: feature resolution)."""
        logits = self.classifier(self.features(V, K_feat, feat_hw, R_cam_grid))
        if out_hw is not None and tuple(out_hw) != tuple(logits.shape[-2:]):
            logits = F.interpolate(logits, size=tuple(out_hw), mode="bilinear", align_corners=False)
        return logits
