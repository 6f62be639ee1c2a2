"""Configuration of the synthetic world, its renderer and the ego drive (frozen dataclasses).

Every length is in metres, speeds in m/s, angles in degrees. Ranges are ``(low, high)``
tuples sampled uniformly by the seeded generator. Load a YAML override with
``skyeye_core.config.load_config(SimConfig, path)`` (unknown keys are an error).
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["TownConfig", "PopulationConfig", "RenderConfig", "DriveConfig", "SimConfig", "SMALL_TOWN"]


@dataclass(frozen=True)
class TownConfig:
    """Road network, cross-section and buildings."""

    nodes_xy: tuple[int, int] = (4, 4)  # intersections along x and y of the street grid
    block_m: tuple[float, float] = (65.0, 95.0)  # distance between neighbouring intersections
    node_jitter_m: float = 6.0
    drop_edge_prob: float = 0.2  # dropped grid edges make T-junctions
    curved_edge_prob: float = 0.4  # edges bent into a gentle S or C curve
    curve_amplitude_m: tuple[float, float] = (6.0, 14.0)
    lane_width_m: float = 3.5  # two lanes per road, one per direction
    parking_prob: float = 0.6  # a road has a parking lane on both sides
    parking_lane_m: float = 2.2
    verge_prob: float = 0.6  # a grass strip (with trees) between curb and sidewalk
    verge_m: tuple[float, float] = (1.6, 3.0)
    sidewalk_m: tuple[float, float] = (2.5, 4.5)
    curb_height_m: float = 0.15
    corner_radius_m: float = 10.0  # curb radius at intersections
    crosswalk_prob: float = 0.5
    margin_m: float = 45.0  # lots around the outer streets
    ground_res_m: float = 0.05  # ground raster cell
    building_width_m: tuple[float, float] = (8.0, 26.0)  # along the street
    building_depth_m: tuple[float, float] = (9.0, 18.0)
    building_floors: tuple[int, int] = (2, 6)
    floor_height_m: tuple[float, float] = (2.9, 3.4)
    building_gap_m: tuple[float, float] = (0.0, 6.0)
    building_setback_m: tuple[float, float] = (0.5, 4.0)  # front yard between sidewalk and facade
    empty_lot_prob: float = 0.08
    l_shape_prob: float = 0.25
    forecourt_prob: float = 0.6  # paved front yard instead of grass
    hedge_prob: float = 0.3
    paved_yard_prob: float = 0.7  # paved yard / courtyard (sidewalk class) around a building
    paved_yard_m: tuple[float, float] = (2.0, 6.0)
    tree_spacing_m: tuple[float, float] = (8.0, 14.0)
    lot_trees_per_block: int = 10
    backyard_buildings_per_block: int = 4  # second-row buildings inside the blocks
    backdrop_rows: int = 2  # rows of trees around the edge of the town
    lamp_spacing_m: float = 28.0


@dataclass(frozen=True)
class PopulationConfig:
    """Parked and moving traffic and people."""

    parked_car_gap_m: tuple[float, float] = (0.8, 3.5)
    parked_skip_prob: float = 0.25  # an empty parking space
    parked_bikes: int = 6
    moving_cars: int = 16
    moving_trucks: int = 4
    pedestrians: int = 40
    cyclists: int = 8
    car_speed_mps: tuple[float, float] = (6.0, 11.0)
    truck_speed_mps: tuple[float, float] = (6.0, 10.0)
    walk_speed_mps: tuple[float, float] = (0.9, 1.6)
    cycle_speed_mps: tuple[float, float] = (3.0, 5.5)
    horizon_s: float = 300.0  # trajectories (and their collision checks) cover this long a drive


@dataclass(frozen=True)
class RenderConfig:
    """Light, camera effects and limits of the ray caster."""

    sun_azimuth_deg: float = 35.0
    sun_elevation_deg: float = 40.0
    ambient: float = 0.45
    exposure_jitter: float = 0.04  # relative, slow sinusoidal drift per frame
    noise_std: float = 1.5  # sensor noise, DN (0..255)
    haze_distance_m: float = 450.0
    max_depth_m: float = 300.0  # hits beyond are unlabelled (255) with depth 0
    near_m: float = 0.05
    cull_range_m: float = 160.0


@dataclass(frozen=True)
class DriveConfig:
    """Ego vehicle and camera rig."""

    speed_mps: tuple[float, float] = (5.0, 12.0)
    max_lateral_accel_mps2: float = 2.0
    rate_hz: float = 10.0
    camera_height_m: float = 1.55
    camera_forward_m: float = 1.2  # camera ahead of base_link (base_link on the ground)
    odom_noise_trans_m: float = 0.0  # per-frame Gaussian noise of the odometry increments
    odom_noise_yaw_deg: float = 0.0
    start_time_ns: int = 1_700_000_000_000_000_000  # fixed, so bags are byte-identical


@dataclass(frozen=True)
class SimConfig:
    town: TownConfig = field(default_factory=TownConfig)
    population: PopulationConfig = field(default_factory=PopulationConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)


# A 3 x 3 intersection town for fast tests (same generator, smaller raster).
SMALL_TOWN = SimConfig(
    town=TownConfig(nodes_xy=(3, 3), block_m=(60.0, 75.0), margin_m=35.0),
    population=PopulationConfig(moving_cars=8, moving_trucks=2, pedestrians=20, cyclists=4, horizon_s=120.0),
)
