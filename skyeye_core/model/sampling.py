"""Torch-side coordinate conversions for ``grid_sample`` (one convention: align_corners=False).

The numpy owners of these conventions are :mod:`skyeye_core.geometry.camera` (pixel centres,
:func:`~skyeye_core.geometry.camera.scale_intrinsics`) and
:class:`~skyeye_core.geometry.grid.GridSpec` (voxel centres on integer indices). These are the
same formulas on tensors, so they run inside the network and the exported graph:

* a pixel coordinate ``u`` (centre of pixel 0 at 0.0) of an axis with ``n`` pixels maps to
  the grid_sample coordinate ``(u + 0.5) / n * 2 - 1``;
* a grid point at ``p`` metres on an axis ``[lo, lo + n * voxel_m)`` maps to
  ``(p - lo) / (n * voxel_m) * 2 - 1`` (voxel centre ``i`` -> ``(i + 0.5) / n * 2 - 1``).
"""

from __future__ import annotations

import torch

from ..geometry.grid import GridSpec

__all__ = ["scale_intrinsics_t", "pixel_to_unit", "grid_metres_to_unit", "grid_extent_tensors"]


def scale_intrinsics_t(K: torch.Tensor, sx: float | torch.Tensor, sy: float | torch.Tensor) -> torch.Tensor:
    """``(B, 3, 3)`` intrinsics of an image resized by ``(sx, sy)``; same semantics as
    :func:`skyeye_core.geometry.scale_intrinsics` (``fx' = fx sx``, ``cx' = (cx + 0.5) sx - 0.5``)."""
    row0 = torch.stack([K[:, 0, 0] * sx, K[:, 0, 1] * sx, (K[:, 0, 2] + 0.5) * sx - 0.5], dim=-1)
    row1 = torch.stack([K[:, 1, 0] * sy, K[:, 1, 1] * sy, (K[:, 1, 2] + 0.5) * sy - 0.5], dim=-1)
    return torch.stack([row0, row1, K[:, 2, :]], dim=1)


def pixel_to_unit(u: torch.Tensor, n: int | torch.Tensor) -> torch.Tensor:
    """Pixel coordinate(s) on an axis of ``n`` pixels -> grid_sample coordinate (align_corners=False)."""
    return (u + 0.5) / n * 2.0 - 1.0


def grid_extent_tensors(grid: GridSpec, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(lo (3,), size (3,))`` of the grid in metres, order (x, y, z), dtype/device of ``like``."""
    lo = torch.tensor([grid.x_min_m, grid.y_min_m, grid.z_min_m], dtype=like.dtype, device=like.device)
    size = torch.tensor(
        [grid.num_x * grid.voxel_m, grid.num_y * grid.voxel_m, grid.num_z * grid.voxel_m],
        dtype=like.dtype, device=like.device,
    )
    return lo, size


def grid_metres_to_unit(p_grid: torch.Tensor, grid: GridSpec) -> torch.Tensor:
    """Points ``(..., 3)`` in grid metres (x, y, z) -> grid_sample coordinates of the voxel tensor."""
    lo, size = grid_extent_tensors(grid, p_grid)
    return (p_grid - lo) / size * 2.0 - 1.0
