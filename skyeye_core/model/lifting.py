"""Lifting an image feature map to the voxel grid with a learned depth distribution (reference 2.3).

For every voxel centre ``p`` (from ``grid.voxel_centres_m()``, grid frame, metres):

1. ``p_cam = R_cam_grid p`` (identity unless a pitch/roll levels the grid);
2. project with the feature-level intrinsics: ``(u, v)`` in feature pixels, depth ``z = p_cam.z``;
3. ``feature = feat_fused(u, v)`` (bilinear), zero where ``(u, v)`` is outside the feature map
   (``[-0.5, W - 0.5) x [-0.5, H - 0.5)``) or the voxel is behind the camera;
4. ``prob = P(u, v, bin(z))`` (trilinear in (u, v, bin) over the softmax depth distribution); with
   ``depth_bin_indexing = metric`` bin k covers ``z_min + [k, k+1) * dz`` metres,
   ``dz = z_range / D`` (so with D = num_z the bin centres are the voxel-slice centres), and
   voxels with z outside ``[z_min, z_max]`` get 0;
5. voxel feature = feature x prob (LSS-style lifting evaluated at voxel positions).

Then 3-D refinement convs give ``V0 (B, C, Z, Y, X)``.

Without a levelling rotation every voxel of slice ``iz`` has the same depth, so the bin
interpolation weights are constants of the grid: the distribution is first mixed into one map
per slice (a fixed ``(Z, D)`` matrix) and then bilinearly sampled per slice, instead of a 3-D
grid_sample over ``(D, H, W)`` (same numbers, about 10x faster in ONNX Runtime). With
``R_cam_grid`` the general 3-D lookup is used.

``sampler = separable`` (the lite profile) goes further: without rotation and skew, ``u``
depends only on (x, z) and ``v`` only on (y, z), so bilinear sampling factorises into two
small matrix products per slice (tent weights built from ``K_feat`` in the graph). Same
numbers as grid_sample (tested), several times faster on CPU for small grids; it ignores
``K[0, 1]`` (rectified cameras have no skew) and falls back to grid_sample with ``R_cam_grid``.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.grid import GridSpec
from .config import GeometryConfig
from .layers import SeparableConv, conv3d_bn_act, conv_bn_act, kaiming_init
from .sampling import pixel_to_unit

__all__ = ["DepthHead", "VoxelLifting", "VoxelRefine", "voxel_centres_tensor", "slice_bin_weights"]

_EPS_Z = 1e-5


def voxel_centres_tensor(grid: GridSpec) -> torch.Tensor:
    """Voxel centres ``(Z, Y, X, 3)`` float32, grid metres, last axis (x, y, z)."""
    x, y, z = grid.voxel_centres_m()
    zz, yy, xx = np.meshgrid(z, y, x, indexing="ij")
    return torch.from_numpy(np.stack([xx, yy, zz], axis=-1).astype(np.float32))


def slice_bin_weights(grid: GridSpec, depth_bins: int, indexing: str = "metric") -> np.ndarray:
    """``(Z, D)`` linear-interpolation weights of the depth bins read by each voxel slice.

    Row ``iz`` holds the weights with which a voxel at depth ``z_centre[iz]`` (no rotation) reads
    the D bins: ``metric`` indexing clamps to the first/last bin (border padding), ``official``
    drops taps outside the bins (zeros padding), exactly as the 3-D grid_sample would.
    """
    _, _, z = grid.voxel_centres_m()
    d = int(depth_bins)
    if indexing == "metric":
        kc = (z - grid.z_min_m) / (grid.z_max_m - grid.z_min_m) * d - 0.5
        kc = np.clip(kc, 0.0, d - 1.0)
    else:
        kc = z * d / (d - 1) - 0.5
    w = np.zeros((grid.num_z, d), dtype=np.float64)
    k0 = np.floor(kc).astype(np.int64)
    frac = kc - k0
    for iz in range(grid.num_z):
        for k, wk in ((k0[iz], 1.0 - frac[iz]), (k0[iz] + 1, frac[iz])):
            if 0 <= k < d and wk > 0:
                w[iz, k] += wk
    return w


class DepthHead(nn.Module):
    """``feat_wide (B, C2, H, W) -> depth logits (B, D, H, W)``: 3x3 + 3x3 (BN, LeakyReLU) + 1x1.

    With ``fine_ch`` (the encoder's ``lift_stride_v = 4``) the hidden map is upsampled to the size of ``fine
    (B, fine_ch, Hf, Wf)``, and a separable conv of it plus a 1x1 lateral of ``fine`` is added as a residual (BN scale
    starting at 0) before the 1x1: logits ``(B, D, Hf, Wf)``. Softmax over D (done by the caller) gives one categorical depth distribution per pixel.
    """

    def __init__(self, in_ch: int, hidden: int, bins: int, fine_ch: int = 0) -> None:
        super().__init__()
        self.body = nn.Sequential(conv_bn_act(in_ch, hidden, 3), conv_bn_act(hidden, hidden, 3))
        if fine_ch:
            self.fine_lat = nn.Sequential(nn.Conv2d(fine_ch, hidden, 1, bias=False), nn.BatchNorm2d(hidden))
            self.fine_smooth = SeparableConv(hidden, hidden)
        self.logits = nn.Conv2d(hidden, bins, 1, bias=True)
        kaiming_init(self)
        if fine_ch:  # residual, starts as the upsampled stride-8 hidden map (a grown checkpoint's logits, upsampled)
            nn.init.zeros_(self.fine_smooth[2].weight)

    def forward(self, feat_wide: torch.Tensor, fine: torch.Tensor | None = None) -> torch.Tensor:
        h = self.body(feat_wide)
        if fine is not None:
            h = F.interpolate(h, size=fine.shape[-2:], mode="bilinear", align_corners=False)
            h = h + self.fine_smooth(h + self.fine_lat(fine))
        return self.logits(h)


class VoxelRefine(nn.Sequential):
    """3x3x3 Conv3d + BN + LeakyReLU blocks: ``(B, C_in, Z, Y, X) -> (B, channels[-1], Z, Y, X)``."""

    def __init__(self, in_ch: int, channels: tuple[int, ...]) -> None:
        layers = []
        for c in channels:
            layers.append(conv3d_bn_act(in_ch, c, 3))
            in_ch = c
        super().__init__(*layers)
        kaiming_init(self)


class VoxelLifting(nn.Module):
    """Feature map + depth distribution -> voxel features (no parameters).

    Args:
        grid: the voxel grid.
        depth_bins: D, the number of bins of the distribution.
        geometry: which depth-bin indexing to use (``metric`` or the ``official`` quirk).
    """

    def __init__(self, grid: GridSpec, depth_bins: int, geometry: GeometryConfig | None = None,
                 sampler: str = "grid_sample") -> None:
        super().__init__()
        if sampler not in ("grid_sample", "separable"):
            raise ValueError(f"lifting sampler {sampler!r}: expected 'grid_sample' or 'separable'")
        self.sampler = sampler
        self.grid = grid
        self.depth_bins = int(depth_bins)
        self.geometry = geometry or GeometryConfig()
        self.register_buffer("centres", voxel_centres_tensor(grid).reshape(1, -1, 3), persistent=False)
        x_c, y_c, z_c = (torch.tensor(a, dtype=torch.float32) for a in grid.voxel_centres_m())
        self.register_buffer("x_c", x_c, persistent=False)
        self.register_buffer("y_c", y_c, persistent=False)
        self.register_buffer("z_c", z_c, persistent=False)
        w = slice_bin_weights(grid, self.depth_bins, self.geometry.depth_bin_indexing)
        self.register_buffer("slice_weights", torch.from_numpy(w.astype(np.float32)), persistent=False)

    def project(self, K_feat: torch.Tensor, feat_hw: tuple[int, int], R_cam_grid: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sampling coordinates of every voxel centre.

        Args:
            K_feat: ``(B, 3, 3)`` intrinsics in feature pixels.
            feat_hw: ``(Hf, Wf)`` of the feature map.
            R_cam_grid: optional ``(B, 3, 3)`` camera-from-grid rotation.
        Returns:
            ``uv_unit (B, N, 2)`` grid_sample coordinates in the feature map, ``k_unit (B, N)``
            grid_sample coordinate along the depth bins, ``mask (B, N)`` float 1 where the voxel
            is in front of the camera, inside the feature map and inside the depth range.
        """
        p = self.centres.to(K_feat.dtype).expand(K_feat.shape[0], -1, -1)
        if R_cam_grid is not None:
            p = p @ R_cam_grid.to(K_feat.dtype).transpose(1, 2)
        x, y, z = p.unbind(-1)  # (B, N) each
        front, inv_z = _inverse_depth(z)
        K = K_feat
        # The separable path's formula (elementwise, no matmul), plus the skew term it ignores
        # (adding 0 * y/z leaves u bit-identical when K[0, 1] = 0): see _pixel_coord.
        u = _pixel_coord(K[:, 0, 0:1], x, inv_z, K[:, 0, 2:3]) + K[:, 0, 1:2] * (y * inv_z)
        v = _pixel_coord(K[:, 1, 1:2], y, inv_z, K[:, 1, 2:3])
        hf, wf = feat_hw
        inside = front & _inside_pixels(u, wf) & _inside_pixels(v, hf)
        g = self.grid
        if self.geometry.depth_bin_indexing == "metric":
            k_unit = (z - g.z_min_m) / (g.z_max_m - g.z_min_m) * 2.0 - 1.0
            inside = inside & _inside_depth_range(z, g)
        else:  # the official code: metric z divided by (bins - 1)
            k_unit = 2.0 * z / (self.depth_bins - 1) - 1.0
        uv_unit = torch.stack([pixel_to_unit(u, wf), pixel_to_unit(v, hf)], dim=-1).clamp(-3.0, 3.0)
        return uv_unit, k_unit.clamp(-3.0, 3.0), inside.to(K_feat.dtype)

    def forward(self, feat: torch.Tensor, depth_probs: torch.Tensor, K_feat: torch.Tensor,
                R_cam_grid: torch.Tensor | None = None) -> torch.Tensor:
        """Lift.

        Args:
            feat: ``(B, C, Hf, Wf)`` image features.
            depth_probs: ``(B, D, Hf, Wf)`` per-pixel depth distribution (sums to 1 over D).
            K_feat: ``(B, 3, 3)`` intrinsics in pixels of ``feat``.
            R_cam_grid: optional ``(B, 3, 3)`` camera-from-grid rotation.
        Returns:
            ``(B, C, Z, Y, X)`` voxel features.
        """
        if self.sampler == "separable" and R_cam_grid is None:
            return self._lift_separable(feat, depth_probs, K_feat)
        b, c = feat.shape[:2]
        nz, ny, nx = self.grid.voxel_shape_zyx
        uv, k, mask = self.project(K_feat, (feat.shape[-2], feat.shape[-1]), R_cam_grid)
        f = F.grid_sample(feat, uv.view(b, nz * ny, nx, 2), mode="bilinear", padding_mode="border",
                          align_corners=False)  # (B, C, Z*Y, X)
        if R_cam_grid is None:  # depth is constant per slice: mix bins per slice, then sample 2-D
            per_slice = F.conv2d(depth_probs, self.slice_weights.to(depth_probs.dtype)[:, :, None, None])
            prob = F.grid_sample(per_slice.reshape(b * nz, 1, *depth_probs.shape[-2:]), uv.view(b * nz, ny, nx, 2),
                                 mode="bilinear", padding_mode="border", align_corners=False)
            prob = prob.view(b, 1, nz, ny, nx)
        else:
            pad = "border" if self.geometry.depth_bin_indexing == "metric" else "zeros"
            g3 = torch.cat([uv, k.unsqueeze(-1)], dim=-1).view(b, nz, ny, nx, 3)
            prob = F.grid_sample(depth_probs.unsqueeze(1), g3, mode="bilinear", padding_mode=pad,
                                 align_corners=False)  # (B, 1, Z, Y, X)
        weight = prob * mask.view(b, 1, nz, ny, nx)
        return f.view(b, c, nz, ny, nx) * weight

    def _lift_separable(self, feat: torch.Tensor, depth_probs: torch.Tensor, K_feat: torch.Tensor) -> torch.Tensor:
        """The factorised bilinear lookup (no rotation, no skew); same result as the grid_sample path."""
        b, c, hf, wf = feat.shape
        nz, ny, nx = self.grid.voxel_shape_zyx
        dt = feat.dtype
        z = self.z_c.to(dt)
        front, inv_z = _inverse_depth(z)  # (Z,)
        fx, cx = K_feat[:, 0, 0].to(dt), K_feat[:, 0, 2].to(dt)
        fy, cy = K_feat[:, 1, 1].to(dt), K_feat[:, 1, 2].to(dt)
        # Same expression, same operand order as project(): the inside masks agree bit for bit.
        u = _pixel_coord(fx.view(b, 1, 1), self.x_c.to(dt).view(1, 1, nx), inv_z.view(1, nz, 1),
                         cx.view(b, 1, 1))  # (B, Z, X)
        v = _pixel_coord(fy.view(b, 1, 1), self.y_c.to(dt).view(1, 1, ny), inv_z.view(1, nz, 1),
                         cy.view(b, 1, 1))  # (B, Z, Y)
        w_u = _tent_weights(u, wf) * _inside_pixels(u, wf).to(dt).unsqueeze(-1)  # (B, Z, X, Wf)
        w_v = _tent_weights(v, hf) * _inside_pixels(v, hf).to(dt).unsqueeze(-1)  # (B, Z, Y, Hf)
        zmask = front
        if self.geometry.depth_bin_indexing == "metric":
            zmask = zmask & _inside_depth_range(z, self.grid)
        w_v = w_v * zmask.to(dt).view(1, nz, 1, 1)
        # Broadcast matmuls, no reshapes of the (dynamic) feature size: they export to ONNX MatMul
        # (Einsum is slow in ONNX Runtime) without shape guards.
        w_u_t = w_u.transpose(-1, -2)  # (B, Z, Wf, X)
        if self.training:  # training: one large GEMM instead of B*C*Z small ones (same numbers; not exported)
            cols = torch.bmm(feat.reshape(b, c * hf, wf), w_u_t.permute(0, 2, 1, 3).reshape(b, wf, nz * nx))
            f = torch.einsum("bzyh,bchzx->bczyx", w_v, cols.view(b, c, hf, nz, nx))
        else:
            cols = feat.unsqueeze(2) @ w_u_t.unsqueeze(1)  # (B, C, Z, Hf, X)
            f = w_v.unsqueeze(1) @ cols  # (B, C, Z, Y, X)
        per_slice = F.conv2d(depth_probs, self.slice_weights.to(dt)[:, :, None, None])  # (B, Z, Hf, Wf)
        prob = w_v @ per_slice @ w_u_t  # (B, Z, Y, X)
        return f * prob.unsqueeze(1)


def _inverse_depth(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(front, inv_z)`` of depths ``z (...)``: ``front = z > _EPS_Z``, ``inv_z = 1 / z`` there, else 0."""
    front = z > _EPS_Z
    inv_z = torch.where(front, 1.0 / torch.where(front, z, torch.ones_like(z)), torch.zeros_like(z))
    return front, inv_z


def _pixel_coord(focal: torch.Tensor, offset_m: torch.Tensor, inv_z: torch.Tensor,
                 centre: torch.Tensor) -> torch.Tensor:
    """The one projection formula of every sampler path: ``focal * (offset_m * inv_z) + centre``.

    Elementwise multiplies and adds only (each IEEE-rounded the same way on every CPU and ISA),
    never a matrix product, whose BLAS/oneDNN kernel may accumulate in another order or with FMA.
    Both paths call this with the same operands, so the inside test below sees the same bits.
    """
    return focal * (offset_m * inv_z) + centre


def _inside_pixels(coord: torch.Tensor, n: int) -> torch.Tensor:
    """The one inside rule (half-pixel, half-open): ``-0.5 <= coord < n - 0.5`` for an axis of n pixels.

    A coordinate exactly on the lower edge is inside, one exactly on the upper edge is outside.
    """
    return (coord >= -0.5) & (coord < n - 0.5)


def _inside_depth_range(z: torch.Tensor, grid: GridSpec) -> torch.Tensor:
    """Metric depth-bin indexing: ``z_min <= z <= z_max`` (closed) reads the bins."""
    return (z >= grid.z_min_m) & (z <= grid.z_max_m)


def _tent_weights(coord: torch.Tensor, n: int) -> torch.Tensor:
    """Bilinear (tent) weights ``(..., n)`` of pixel coordinates ``coord (...)`` clamped to ``[0, n - 1]``
    (grid_sample's border padding)."""
    c = coord.clamp(0.0, n - 1.0).unsqueeze(-1)
    idx = torch.arange(n, dtype=coord.dtype, device=coord.device)
    return (1.0 - (c - idx).abs()).clamp(min=0.0)
