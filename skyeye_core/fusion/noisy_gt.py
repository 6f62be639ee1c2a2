"""``NoisyGtModel``: a stand-in for a trained BEV model that returns the BEV GT with a documented corruption.

Until a trained model scores well enough to measure fusion with, the fusion benchmark feeds this double.
Per frame (seeded by ``(seed, frame index)``, so a run is reproducible) it tiles the grid into square blocks
of ``block_cells`` x ``block_cells`` cells and corrupts each block with probability

    p(z) = frac_near + (frac_far - frac_near) * z_centre / Z      (z = depth row, 0 nearest the camera)

so far cells are worse than near ones, as with a real monocular model. A corrupted block takes one random
class for the whole block (blob-like errors, not salt-and-pepper noise a median filter would remove); a cell
whose GT already is that class takes the next class id instead, so every corrupted GT-known cell is wrong.
GT-unknown cells (255) stay 255. The confidence depends on range only, linearly from ``conf_near`` at the
nearest row to ``conf_far`` at the farthest, never on whether the cell was corrupted (the double does not
know its own errors, like a real model's calibrated but imperfect confidence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..classes import IGNORE_ID
from ..geometry import GridSpec

__all__ = ["NoisyGtConfig", "NoisyGtModel"]


@dataclass(frozen=True)
class NoisyGtConfig:
    """Corruption of the GT double (see the module docstring)."""

    frac_near: float = 0.10
    frac_far: float = 0.50
    block_cells: int = 4
    conf_near: float = 0.9
    conf_far: float = 0.5
    num_classes: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("frac_near", "frac_far", "conf_near", "conf_far"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"NoisyGtConfig.{name}: expected 0..1, got {getattr(self, name)}")
        if self.block_cells < 1 or self.num_classes < 2:
            raise ValueError("NoisyGtConfig: block_cells >= 1 and num_classes >= 2 required")


class NoisyGtModel:
    """``model(gt_zx, frame_index) -> (classes (Z, X) uint8, confidence (Z, X) float32)``, tensor view."""

    def __init__(self, grid: GridSpec, config: NoisyGtConfig | None = None) -> None:
        self.grid = grid
        self.config = config or NoisyGtConfig()
        c = self.config
        nz, nx = grid.bev_shape_zx
        b = c.block_cells
        self._blocks = (-(-nz // b), -(-nx // b))
        zc = (np.arange(self._blocks[0]) * b + b / 2) / nz  # block centre depth, 0..1
        self._p_block = np.clip(c.frac_near + (c.frac_far - c.frac_near) * zc, 0, 1)[:, None]
        z = (np.arange(nz) + 0.5) / nz
        self._conf = np.repeat((c.conf_near + (c.conf_far - c.conf_near) * z).astype(np.float32)[:, None], nx, 1)

    def corruption_fraction(self, gt_zx: np.ndarray) -> float:
        """Expected fraction of the GT-known cells of ``gt_zx`` that a frame corrupts."""
        known = np.asarray(gt_zx) != IGNORE_ID
        nz, nx = self.grid.bev_shape_zx
        p = np.repeat(self._p_block[:, 0], self.config.block_cells)[:nz]
        return float((known * p[:, None]).sum() / max(1, known.sum()))

    def __call__(self, gt_zx: np.ndarray, frame_index: int) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        gt = np.asarray(gt_zx, dtype=np.uint8)
        nz, nx = self.grid.bev_shape_zx
        if gt.shape != (nz, nx):
            raise ValueError(f"NoisyGtModel: GT has shape {gt.shape}; expected {(nz, nx)}")
        rng = np.random.default_rng([int(c.seed), int(frame_index)])
        hit = rng.random(self._blocks) < self._p_block
        cls = rng.integers(0, c.num_classes, self._blocks).astype(np.uint8)
        b = c.block_cells
        hit_c = np.repeat(np.repeat(hit, b, 0), b, 1)[:nz, :nx]
        cls_c = np.repeat(np.repeat(cls, b, 0), b, 1)[:nz, :nx]
        wrong = np.where(cls_c == gt, (cls_c + 1) % c.num_classes, cls_c).astype(np.uint8)
        out = np.where(hit_c & (gt != IGNORE_ID), wrong, gt)
        return out, self._conf.copy()
