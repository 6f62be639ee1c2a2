"""Temporal fusion of single-frame BEV predictions into a rolling local map in the odom frame.

* :mod:`.config`: :class:`FusionConfig` (frozen, from YAML, unknown keys rejected).
* :mod:`.window`: the rolling ring-buffer window and where a frame's cells land in it.
* :mod:`.local_map`: :class:`LocalMap`, per-class evidence with per-observation decay.
* :mod:`.scoring`: :class:`FusionScorer`, fused vs single-frame scores against BEV GT accumulated
  into the same odom-frame map.
* :mod:`.noisy_gt`: :class:`NoisyGtModel`, the GT-with-corruption model double for benchmarks.

numpy (and OpenCV's warpAffine for the nearest-cell resampling); no ROS (the node in ``skyeye_ros/node`` and replay call it). See docs/fusion.md.
"""

from .config import FusionConfig, load_fusion_config
from .local_map import LocalMap, MapView, decay_table
from .noisy_gt import NoisyGtConfig, NoisyGtModel
from .scoring import FusionScorer, LabelMap
from .window import RollingWindow, ground_affine

__all__ = ["FusionConfig", "load_fusion_config", "LocalMap", "MapView", "decay_table", "RollingWindow",
           "ground_affine", "FusionScorer", "LabelMap", "NoisyGtConfig", "NoisyGtModel"]
