"""Every parameter of the pseudolabel generator (skyeye-reference.md section 7.2 table), one frozen dataclass.

Load with :func:`load_pseudolabel_config` (YAML, unknown keys and impossible values are errors) or use the
defaults. The shipped profile ``skyeye_core/profiles/pseudolabels.yaml`` spells out every default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

from ..classes import BEV_CLASSES, BEV_DYNAMIC, BEV_STATIC
from ..config import ConfigError, load_config, replace_config
from ..depth.fused import FusedDepthConfig
from ..depth.geometric import GeometricDepthConfig

__all__ = [
    "DynamicClassConfig",
    "DynamicConfig",
    "PseudolabelConfig",
    "load_pseudolabel_config",
    "default_profile_path",
    "STATIC_NAMES",
    "DYNAMIC_NAMES",
    "DepthSource",
    "DEPTH_SOURCES",
]

STATIC_NAMES: tuple[str, ...] = tuple(BEV_CLASSES[i] for i in BEV_STATIC)
DYNAMIC_NAMES: tuple[str, ...] = tuple(BEV_CLASSES[i] for i in BEV_DYNAMIC)
DepthSource = Literal["pred", "gt", "geometric", "fused"]
LiftMode = Literal["depth", "ipm"]
DynamicMode = Literal["box", "cluster", "points"]
FlatDepthMode = Literal["depth", "ground_plane"]
DEPTH_SOURCES: tuple[str, ...] = get_args(DepthSource)
LIFT_MODES: tuple[str, ...] = get_args(LiftMode)
DYNAMIC_MODES: tuple[str, ...] = get_args(DynamicMode)
FLAT_DEPTH_MODES: tuple[str, ...] = get_args(FlatDepthMode)
_MOVED = {"window_past": "window_past/window_future are gone: the window is the extract's windows.json "
                         "(`skyeye extract --pseudolabel-window B,A`), one source of truth"}
_MOVED["window_future"] = _MOVED["window_past"]


def _range_ok(r: tuple[float, float]) -> bool:
    return len(r) == 2 and all(math.isfinite(v) for v in r) and 0 < r[0] <= r[1]


@dataclass(frozen=True)
class DynamicClassConfig:
    """Clustering and box parameters of one dynamic class.

    Attributes:
        eps_m: DBSCAN neighbourhood radius, metres.
        min_samples: DBSCAN core-point count (counts original points: voxel weights are used).
        min_cluster_points: clusters with fewer points (after voxel downsampling) are dropped.
        length_m: (min, max) box length prior, metres (along the heading).
        width_m: (min, max) box width prior, metres.
    """

    eps_m: float = 0.5
    min_samples: int = 10
    min_cluster_points: int = 20
    length_m: tuple[float, float] = (3.5, 5.5)
    width_m: tuple[float, float] = (1.5, 2.2)

    def __post_init__(self) -> None:
        if not (self.eps_m > 0 and math.isfinite(self.eps_m)):
            raise ValueError(f"eps_m must be > 0, got {self.eps_m}")
        if self.min_samples < 1 or self.min_cluster_points < 1:
            raise ValueError("min_samples and min_cluster_points must be >= 1")
        for name in ("length_m", "width_m"):
            if not _range_ok(getattr(self, name)):
                raise ValueError(f"{name} must be (min, max) with 0 < min <= max, got {getattr(self, name)}")


@dataclass(frozen=True)
class DynamicConfig:
    """Per-class parameters of the four dynamic BEV classes (reference table defaults)."""

    person: DynamicClassConfig = DynamicClassConfig(0.3, 5, 8, (0.4, 1.0), (0.4, 1.0))
    two_wheeler: DynamicClassConfig = DynamicClassConfig(0.3, 5, 20, (1.5, 2.2), (0.5, 1.0))
    car: DynamicClassConfig = DynamicClassConfig(0.5, 10, 20, (3.5, 5.5), (1.5, 2.2))
    truck: DynamicClassConfig = DynamicClassConfig(0.5, 10, 20, (5.0, 12.0), (2.0, 3.0))

    def for_bev_id(self, bev_id: int) -> DynamicClassConfig:
        return getattr(self, BEV_CLASSES[bev_id])


# The stixel overhang rule of the pseudolabels' geometric depth (session 14, chosen on tuning towns 15 and 20:
# docs/pseudolabels.md "Overhangs"); the depth network's profiles set their own (``loss.ground_overhang_m``).
PSEUDOLABEL_OVERHANG_M: dict[str, float] = {"person": 0.3, "two_wheeler": 0.6}


@dataclass(frozen=True)
class PseudolabelConfig:
    """All knobs of the generator. Distances in metres, counts in points/frames/cells.

    Window: the extract's ``windows.json`` (``skyeye extract --pseudolabel-window B,A``; not a setting here).
    ``depth`` is the depth source (``pred``: depth_pred/, ``gt``: depth_gt/, ``geometric``: ground plane + stixels
    from the FV label and the extrinsics, ``fused``: see :mod:`skyeye_core.depth.fused`). ``accumulate=False`` uses t0 alone (Table 3 "no accumulation"); ``lift="ipm"`` replaces depth by the
    flat-ground intersection (Table 3 "IPM instead of depth"); ``dynamic_mode`` is ``box`` (full method),
    ``cluster`` (DBSCAN, cluster cells without boxes) or ``points`` (no clustering, no box).
    """

    # depth source / ablations
    depth: DepthSource = "geometric"
    accumulate: bool = True
    lift: LiftMode = "depth"
    dynamic_mode: DynamicMode = "box"
    geometric: GeometricDepthConfig = field(default_factory=lambda: GeometricDepthConfig(overhang_m=PSEUDOLABEL_OVERHANG_M))
    fused: FusedDepthConfig = field(default_factory=FusedDepthConfig)
    # lifting
    min_depth_m: float = 0.1
    max_depth_m: float = 40.0
    dynamic_max_depth_m: float | None = 55.0  # person, two-wheeler, car, truck: own range; None = max_depth_m
    pixel_stride: int = 1
    voxel_m: float | None = None  # per-frame voxel downsampling in x, z; None = the grid's BEV cell edge
    voxel_y_m: float | None = None  # ... in y (down); None = 3 x that
    static_column_votes: bool = True  # static classes: one point per (x, z) column and class per frame
    building_extrude_m: float = 0.0  # building points also vote the cells up to this far behind them along the ray
    ipm_camera_height_m: float | None = None  # None = height of the camera above base_link (z of T_base_cam)
    # flat classes (road, sidewalk, terrain): depth as given, or the ray's hit on the frame's fitted ground plane
    flat_depth: FlatDepthMode = "depth"
    ground_plane_range_m: float = 20.0
    # ground / height filter for flat classes
    ground_filter: bool = True
    ground_tolerance_m: float = 0.5
    ground_tile_m: float = 2.0
    ground_bin_m: float = 0.1
    dynamic_window: tuple[int, int] = (5, 30)  # (past, future) frames of the window whose dynamic points are used
    # dynamic consistency with the t0 FV labels
    dynamic_consistency: bool = True
    depth_consistency_rel: float | None = None  # e.g. 0.1: also require |z - D0(u, v)| < 10 % of D0
    free_space_check: bool = True  # D0 - margin <= z <= D0 + margin + class max length (see dynamic_filter)
    free_space_margin_m: float = 0.3
    free_space_margin_rel: float = 0.01
    min_surface_points: int = 3  # with the free-space check: a cluster needs this many points on the t0 surface
    # static densification
    static_priority: tuple[str, ...] = ("building", "sidewalk", "terrain", "road")  # tie-break, highest first
    closing_kernel_cells: int = 5
    closing_iterations: int = 2
    min_votes: int = 1
    fov_mask: bool = True
    level_grid: bool = True  # BEV grid levelled by gravity (odom z up), as the BEV ground truth
    # instances and boxes
    cluster_voxel_m: float = 0.1
    cluster_in_3d: bool = True
    max_cluster_points: int = 10000  # per class; above it the DBSCAN voxel grows by 1.5x until under (bounded cost)
    dynamic: DynamicConfig = field(default_factory=DynamicConfig)
    ransac_iterations: int = 200
    ransac_min_points: int = 5
    ransac_inlier_m: float = 0.15
    ransac_seed: int = 0
    grow_away_from_camera: bool = True
    box_percentile: float = 1.0  # a box's observed extents span its points' p-th to (100 - p)-th percentile
    # outputs
    vis_every: int = 25  # side-by-side picture every N-th written frame; 0 = none

    def __post_init__(self) -> None:  # noqa: C901 - a flat list of checks reads best
        def bad(msg: str) -> None:
            raise ValueError(msg)

        if self.depth not in DEPTH_SOURCES:
            bad(f"depth must be one of {DEPTH_SOURCES}, got {self.depth!r}")
        if not (0.0 <= self.box_percentile < 50.0):
            bad(f"box_percentile must be in [0, 50), got {self.box_percentile}")
        if len(self.dynamic_window) != 2 or min(self.dynamic_window) < 0:
            bad(f"dynamic_window must be (past, future) with both >= 0, got {self.dynamic_window}")
        if self.flat_depth not in FLAT_DEPTH_MODES:
            bad(f"flat_depth must be one of {FLAT_DEPTH_MODES}, got {self.flat_depth!r}")
        if self.lift not in LIFT_MODES:
            bad(f"lift must be one of {LIFT_MODES}, got {self.lift!r}")
        if self.dynamic_mode not in DYNAMIC_MODES:
            bad(f"dynamic_mode must be one of {DYNAMIC_MODES}, got {self.dynamic_mode!r}")
        if not (0 <= self.min_depth_m < self.max_depth_m and math.isfinite(self.max_depth_m)):
            bad(f"need 0 <= min_depth_m < max_depth_m < inf, got {self.min_depth_m}, {self.max_depth_m}")
        if self.pixel_stride < 1:
            bad(f"pixel_stride must be >= 1, got {self.pixel_stride}")
        for name in ("voxel_m", "voxel_y_m", "ipm_camera_height_m", "depth_consistency_rel", "dynamic_max_depth_m"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and math.isfinite(v)):
                bad(f"{name} must be > 0 (or null), got {v}")
        if not (self.building_extrude_m >= 0 and math.isfinite(self.building_extrude_m)):
            bad(f"building_extrude_m must be >= 0 (0 = off), got {self.building_extrude_m}")
        if not (self.free_space_margin_m >= 0 and self.free_space_margin_rel >= 0):
            bad("free_space_margin_m and free_space_margin_rel must be >= 0")
        for name in ("ground_tolerance_m", "ground_tile_m", "ground_bin_m", "cluster_voxel_m", "ransac_inlier_m",
                     "ground_plane_range_m"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                bad(f"{name} must be > 0, got {v}")
        if sorted(self.static_priority) != sorted(STATIC_NAMES):
            bad(f"static_priority must order exactly {STATIC_NAMES}, got {self.static_priority}")
        if self.closing_kernel_cells < 1 or self.closing_iterations < 0:
            bad("closing_kernel_cells must be >= 1 and closing_iterations >= 0")
        if self.min_surface_points < 0:
            bad(f"min_surface_points must be >= 0, got {self.min_surface_points}")
        if self.max_cluster_points < 100:
            bad(f"max_cluster_points must be >= 100, got {self.max_cluster_points}")
        if self.min_votes < 1:
            bad(f"min_votes must be >= 1, got {self.min_votes}")
        if self.ransac_iterations < 1 or self.ransac_min_points < 5:
            bad("ransac_iterations must be >= 1 and ransac_min_points >= 5 (a conic needs 5 points)")
        if self.vis_every < 0:
            bad(f"vis_every must be >= 0, got {self.vis_every}")

    @property
    def static_priority_ids(self) -> tuple[int, ...]:
        """BEV ids of the static classes, highest priority first."""
        return tuple(BEV_CLASSES.index(n) for n in self.static_priority)

    def voxel_for(self, bev_cell_m: float) -> tuple[float, float, float]:
        """Per-frame downsampling voxel edges (x, y, z) for a grid with BEV cells of ``bev_cell_m``."""
        v = self.voxel_m if self.voxel_m is not None else float(bev_cell_m)
        vy = self.voxel_y_m if self.voxel_y_m is not None else 3.0 * v
        return (v, vy, v)


def default_profile_path() -> Path:
    """The shipped profile (every default written out)."""
    return Path(__file__).resolve().parents[1] / "profiles" / "pseudolabels.yaml"


def load_pseudolabel_config(path: str | Path | None = None, overrides: dict | None = None) -> PseudolabelConfig:
    """Config from YAML (``None`` = defaults), then ``overrides`` (dict); errors name the file and key."""
    cfg = PseudolabelConfig()
    if path is not None:
        try:
            cfg = load_config(PseudolabelConfig, path)
        except ConfigError as exc:
            moved = [k for k in exc.unknown_keys if k in _MOVED]
            if moved:
                raise ConfigError(f"{path}: key {moved[0]!r}: {_MOVED[moved[0]]}") from None
            raise
    if overrides:
        for k in overrides:
            if k in _MOVED:
                raise ConfigError(f"pseudolabel config override {k!r}: {_MOVED[k]}")
        cfg = replace_config(cfg, overrides, "pseudolabel config override")
    return cfg
