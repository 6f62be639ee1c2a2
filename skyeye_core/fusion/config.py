"""``FusionConfig``: the parameters of the rolling odom-frame BEV map (frozen, loaded from YAML).

Load a file with :func:`load_fusion_config` (``skyeye_core.config.load_config``: unknown keys are an
error, the message names the file and the key). Every field is documented in docs/fusion.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..config import load_config

__all__ = ["FusionConfig", "load_fusion_config"]


@dataclass(frozen=True)
class FusionConfig:
    """Rolling local map in the odom frame.

    Attributes:
        size_m: edge of the square map, metres; the cell is the model grid's BEV cell, so the map has
            ``round(size_m / grid.bev_cell_m)`` cells per side (538 at the lite grid for 80 m).
        centre_ahead_m: the map is kept centred on the point this far ahead of the camera along its
            ground heading (13 m: the whole 52 m deep camera view fits into an 80 m map while 27 m
            behind the vehicle are kept).
        decay_static: per-observation retention of the evidence of road, sidewalk, building, terrain:
            each time a cell is observed, its evidence for each static class is multiplied by this
            before the new observation is added (1 = never forget; at least 0.01).
        decay_dynamic: the same for person, two-wheeler, car, truck (smaller: moving objects fade fast).
        min_confidence: cells of a frame whose confidence is below this are not an observation.
    """

    size_m: float = 80.0
    centre_ahead_m: float = 13.0
    decay_static: float = 0.9
    decay_dynamic: float = 0.7
    min_confidence: float = 0.0

    def __post_init__(self) -> None:
        for name in ("size_m", "centre_ahead_m", "decay_static", "decay_dynamic", "min_confidence"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"FusionConfig.{name}: expected a finite number, got {v!r}")
        if not 1.0 <= self.size_m <= 2000.0:
            raise ValueError(f"FusionConfig.size_m: expected 1..2000 m, got {self.size_m}")
        if abs(self.centre_ahead_m) > self.size_m / 2:
            raise ValueError(f"FusionConfig.centre_ahead_m: {self.centre_ahead_m} m puts the camera outside the "
                             f"{self.size_m} m map (at most size_m / 2)")
        for name in ("decay_static", "decay_dynamic"):
            if not 0.01 <= getattr(self, name) <= 1.0:
                raise ValueError(f"FusionConfig.{name}: expected 0.01..1, got {getattr(self, name)}")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError(f"FusionConfig.min_confidence: expected 0..1, got {self.min_confidence}")


def load_fusion_config(path: str | Path | None = None) -> FusionConfig:
    """The defaults (``path`` None or '') or a YAML file of :class:`FusionConfig` fields.

    Raises:
        ConfigError: the file is missing, not YAML, has an unknown key or a bad value.
    """
    if path is None or str(path) == "":
        return FusionConfig()
    return load_config(FusionConfig, path)


