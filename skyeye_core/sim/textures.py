"""Seeded, tileable noise texture with a mip pyramid, sampled by surface coordinates in metres.

One texture (``NoiseTexture``) serves every material: surfaces pass their own anchored
coordinates (world x/y for the ground, facade u/v for walls, object-local coordinates for
vehicles) and the pixel footprint in metres. The footprint picks the mip level, so distant
surfaces show the filtered mean instead of flickering grain; that keeps consecutive frames
photometrically consistent (self-supervised depth matches them).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NoiseTexture", "make_noise_texture", "fade_pattern"]


class NoiseTexture:
    """Mip pyramid of a periodic noise tile, values roughly in [-1, 1].

    Attributes:
        texel_m: texel edge of level 0 in metres (at scale 1).
        size: level-0 tile edge in texels (power of two).
    """

    def __init__(self, tile: np.ndarray, texel_m: float) -> None:
        size = tile.shape[0]
        if tile.shape != (size, size) or size & (size - 1):
            raise ValueError(f"noise tile must be square with a power-of-two edge, got {tile.shape}")
        levels = [tile.astype(np.float32)]
        while levels[-1].shape[0] > 1:
            t = levels[-1]
            levels.append(0.25 * (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2]))
        self.texel_m = float(texel_m)
        self.size = size
        self.num_levels = len(levels)
        self._sizes = np.array([lv.shape[0] for lv in levels], dtype=np.int64)
        self._offsets = np.concatenate([[0], np.cumsum(self._sizes**2)[:-1]]).astype(np.int64)
        self._flat = np.concatenate([lv.ravel() for lv in levels])
        # Contrast falls with the level (a filtered mean is flatter); a bounded gain keeps
        # distant surfaces textured (up to 2x) while the coarsest levels still fade out.
        std0 = float(np.std(levels[0]))
        self._level_gain = np.array([min(std0 / max(float(np.std(lv)), 1e-6), 2.0) for lv in levels], dtype=np.float32)

    def sample(self, u_m: np.ndarray, v_m: np.ndarray, footprint_m: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Noise at surface coordinates ``(u_m, v_m)`` (N,) for pixels of footprint (N,) metres.

        ``scale`` stretches the texture (texel = ``texel_m * scale``). Returns float32 (N,).
        """
        texel = self.texel_m * scale
        lvl = np.log2(np.maximum(footprint_m / texel, 1.0)).astype(np.int64)
        np.minimum(lvl, self.num_levels - 1, out=lvl)
        size = self._sizes[lvl]
        iu = np.floor(u_m * (size / (texel * self.size))).astype(np.int64) & (size - 1)
        iv = np.floor(v_m * (size / (texel * self.size))).astype(np.int64) & (size - 1)
        return self._flat[self._offsets[lvl] + iv * size + iu] * self._level_gain[lvl]


def make_noise_texture(seed: int, size: int = 512, texel_m: float = 0.02) -> NoiseTexture:
    """Multi-octave periodic value noise (seeded), normalised to zero mean and unit spread."""
    rng = np.random.default_rng(seed)
    tile = np.zeros((size, size), np.float32)
    amp = 1.0
    cells = size
    total = 0.0
    while cells >= 4:
        grid = rng.standard_normal((cells, cells)).astype(np.float32)
        rep = size // cells
        if rep > 1:  # bilinear upsampling of a periodic grid
            x = (np.arange(size) + 0.5) / rep - 0.5
            i0 = np.floor(x).astype(np.int64)
            f = (x - i0).astype(np.float32)
            i0 %= cells
            i1 = (i0 + 1) % cells
            f = f * f * (3 - 2 * f)
            rows = grid[i0] * (1 - f)[:, None] + grid[i1] * f[:, None]
            layer = rows[:, i0] * (1 - f)[None, :] + rows[:, i1] * f[None, :]
        else:
            layer = grid
        tile += amp * layer
        total += amp * amp
        amp *= 1.35  # coarser octaves a bit stronger (pinkish noise)
        cells //= 2
    tile -= tile.mean()
    tile /= tile.std() * 2.5
    np.clip(tile, -1.0, 1.0, out=tile)
    return NoiseTexture(tile, texel_m)


def fade_pattern(pattern: np.ndarray, mean: float, footprint_m: np.ndarray, feature_m: float) -> np.ndarray:
    """Blend a procedural 0/1 pattern towards its mean where pixels exceed the feature size.

    Anti-aliasing for joints, windows and stripes: ``mean + (pattern - mean) * w`` with
    ``w = clip(1.5 - footprint/feature, 0, 1)``.
    """
    w = np.clip(1.5 - footprint_m / feature_m, 0.0, 1.0)
    return mean + (pattern - mean) * w
