"""Ego-motion warp of the voxel grid into the frame of time step i (reference 3.2).

``warp_voxels(V0, T_cami_cam0, grid)`` gives ``V_i(q) = V0(p0(q))``: for every voxel centre ``q``
of the grid of camera i, ``p0`` is the same world point in the grid of camera 0,

    p0 = T_voxel_grid  T_grid_cam  inv(T_cami_cam0)  T_cam_grid  inv(T_voxel_grid)  q

sampled trilinearly (zeros outside, align_corners=False). The rotation therefore acts about the
camera and the translation is converted from metres once (by ``T_voxel_grid``). The official code
(``warp_pivot = grid_corner``) rotates about voxel index (0, 0, 0), i.e. the grid corner
(-28.6, -17, 0) m; a 10 deg yaw then misplaces a point 20 m ahead by metres. That behaviour is
kept behind the switch only to show the difference.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from ..geometry.grid import GridSpec
from .sampling import pixel_to_unit

__all__ = ["warp_matrix", "warp_voxels"]


def _as_batch(T: torch.Tensor | np.ndarray, b: int, device: torch.device) -> torch.Tensor:
    T = torch.as_tensor(T, dtype=torch.float64, device=device)
    if T.dim() == 2:
        T = T.unsqueeze(0)
    if T.shape[-2:] != (4, 4) or T.shape[0] not in (1, b):
        raise ValueError(f"T_cami_cam0: expected (4, 4) or ({b}, 4, 4), got {tuple(T.shape)}")
    return T.expand(b, 4, 4)


def warp_matrix(T_cami_cam0: torch.Tensor, grid: GridSpec, R_cam_grid: torch.Tensor | None = None,
                pivot: str = "camera") -> torch.Tensor:
    """``(B, 4, 4)`` float64 map from output voxel index (x, y, z) to input voxel index.

    Args:
        T_cami_cam0: ``(B, 4, 4)`` rigid transform carrying frame-0 camera points into frame i (metres).
        grid: the voxel grid.
        R_cam_grid: optional ``(B, 3, 3)`` camera-from-grid rotation (levelled grids).
        pivot: ``camera`` (correct) or ``grid_corner`` (the official code).
    """
    T = T_cami_cam0.to(torch.float64)
    b = T.shape[0]
    eye = torch.eye(4, dtype=torch.float64, device=T.device).expand(b, 4, 4)
    if pivot == "grid_corner":
        T_idx = eye.clone()
        T_idx[:, :3, :3] = T[:, :3, :3]
        T_idx[:, :3, 3] = T[:, :3, 3] / grid.voxel_m
        return torch.linalg.inv(T_idx)
    if pivot != "camera":
        raise ValueError(f"warp pivot {pivot!r}: expected 'camera' or 'grid_corner'")
    A = torch.as_tensor(grid.T_voxel_grid(), dtype=torch.float64, device=T.device).expand(b, 4, 4)
    T_cam_grid = eye.clone()
    if R_cam_grid is not None:
        T_cam_grid[:, :3, :3] = R_cam_grid.to(torch.float64)
    T_grid_cam = T_cam_grid.transpose(1, 2).clone()  # rotation only: inverse = transpose
    T_cam0_cami = torch.linalg.inv(T)
    return A @ T_grid_cam @ T_cam0_cami @ T_cam_grid @ torch.linalg.inv(A)


def warp_voxels(V0: torch.Tensor, T_cami_cam0: torch.Tensor | np.ndarray, grid: GridSpec,
                R_cam_grid: torch.Tensor | None = None, pivot: str = "camera") -> torch.Tensor:
    """Resample ``V0 (B, C, Z, Y, X)`` (grid of camera 0) into the grid of camera i.

    Args:
        V0: voxel features of frame 0.
        T_cami_cam0: ``(4, 4)`` or ``(B, 4, 4)`` transform (metres) from camera-0 to camera-i coordinates.
        grid: the GridSpec of ``V0`` (shape must match).
        R_cam_grid: optional ``(B, 3, 3)`` camera-from-grid rotation.
        pivot: ``camera`` or ``grid_corner`` (the official bug).
    Returns:
        ``(B, C, Z, Y, X)`` warped features, zeros where frame i sees space outside frame 0's grid.
    """
    b = V0.shape[0]
    nz, ny, nx = grid.voxel_shape_zyx
    if tuple(V0.shape[2:]) != (nz, ny, nx):
        raise ValueError(f"warp_voxels: V0 spatial shape {tuple(V0.shape[2:])} != grid {(nz, ny, nx)}")
    M = warp_matrix(_as_batch(T_cami_cam0, b, V0.device), grid, R_cam_grid, pivot)
    iz, iy, ix = torch.meshgrid(
        torch.arange(nz, dtype=torch.float64, device=V0.device),
        torch.arange(ny, dtype=torch.float64, device=V0.device),
        torch.arange(nx, dtype=torch.float64, device=V0.device),
        indexing="ij",
    )
    q = torch.stack([ix, iy, iz], dim=-1).reshape(1, -1, 3)  # output voxel indices (x, y, z)
    src = q @ M[:, :3, :3].transpose(1, 2) + M[:, None, :3, 3]  # (B, N, 3) input indices
    sizes = torch.tensor([nx, ny, nz], dtype=torch.float64, device=V0.device)
    unit = pixel_to_unit(src, sizes).to(V0.dtype).view(b, nz, ny, nx, 3)
    return F.grid_sample(V0, unit, mode="bilinear", padding_mode="zeros", align_corners=False)
