"""Hand-made worlds with known geometry, for known-answer tests (any part may use them).

``flat_world`` is a flat road (z = 0) with an optional raised sidewalk strip (``y >=
sidewalk_from_y_m``), the objects you pass, no agents, and an ego that drives along +x (or a
circular arc) at constant speed.
"""

from __future__ import annotations

import numpy as np

from ..classes import fv_id
from .agents import EgoPlan, polyline_path_from_points
from .config import SimConfig
from .ground import ROAD, SIDEWALK, GroundRaster
from .objects import BOX, Footprints, Material, Prims, car_template, prims_from_rows
from .roads import RoadNetwork
from .textures import make_noise_texture
from .world import World

__all__ = ["flat_world", "box_prim", "parked_car"]


def box_prim(center_xy: tuple[float, float], half_lwh: tuple[float, float, float], yaw: float = 0.0,
             cls: str = "building", colour: tuple[float, float, float] = (0.7, 0.6, 0.5)) -> Prims:
    """An upright box standing on the ground: centre (x, y), half extents (hl, hw, hh), yaw rad."""
    hl, hw, hh = half_lwh
    mat = Material.FACADE if cls == "building" else Material.PAINT
    p = prims_from_rows([(BOX, (center_xy[0], center_xy[1], hh), (hl, hw, hh), mat, cls, colour, (3.0, 3.0))])
    p.yaw[:] = yaw
    return p


def parked_car(center_xy: tuple[float, float], yaw: float, seed: int = 0) -> tuple[Prims, Footprints]:
    """A car template placed at ``center_xy`` with heading ``yaw`` and its BEV footprint."""
    tpl, (L, W) = car_template(np.random.default_rng(seed))
    p = tpl.placed(np.asarray(center_xy, dtype=np.float64)[None], np.array([yaw]))
    fp = Footprints(np.asarray(center_xy, dtype=np.float64).reshape(1, 2), np.array([yaw]), np.array([L / 2]),
                    np.array([W / 2]), np.array([fv_id("car")], np.uint8))
    return p, fp


def flat_world(prims: list[Prims] = (), footprints: list[Footprints] = (), sidewalk_from_y_m: float | None = 6.0,
               extent_m: float = 150.0, speed_mps: float = 8.0, turn_radius_m: float | None = None,
               config: SimConfig | None = None, seed: int = 0) -> World:
    """A flat test world around the origin (see module doc)."""
    cfg = config or SimConfig()
    res = 0.05
    n = int(2 * extent_m / res) + 1
    data = np.full((n, n), ROAD, np.uint8)
    ground = GroundRaster(data, -extent_m, -extent_m, res, cfg.town.curb_height_m)
    if sidewalk_from_y_m is not None:
        row0 = int(np.ceil((sidewalk_from_y_m + extent_m) / res - 0.5))
        data[max(row0, 0):, :] = SIDEWALK
    length = extent_m * 0.9
    if turn_radius_m is None:
        pts = np.stack([np.linspace(0.0, length, 200), np.zeros(200)], axis=1)
    else:  # arc turning left, starting at the origin heading +x
        a = np.linspace(0.0, length / turn_radius_m, 400)
        pts = np.stack([turn_radius_m * np.sin(a), turn_radius_m * (1 - np.cos(a))], axis=1)
    path = polyline_path_from_points(pts)
    t = np.arange(0.0, path.length_m / speed_mps, 0.01)
    ego = EgoPlan(path, t, t * speed_mps)
    static = Prims.concat(list(prims))
    static.obj[:] = np.arange(len(static))
    fps = Footprints.concat(list(footprints))
    return World(seed, cfg, RoadNetwork(np.zeros((0, 2)), [], cfg.town.lane_width_m), ground, static, fps, [], ego,
                 make_noise_texture(seed))
