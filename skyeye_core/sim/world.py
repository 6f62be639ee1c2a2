"""``generate_world(seed)``: the seeded town with its static scenery, agents and ego plan.

World frame = the odometry frame ``odom``: x east, y north, z up, metres, ground at z = 0.
Each part of the town draws from its own random stream (``[seed, part]``), so changing the
population does not move a building.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InputError
from .agents import Agent, EgoPlan, agents_at, make_agents, make_ego_plan
from .config import SimConfig
from .ground import GroundRaster, build_ground
from .objects import Footprints, Prims
from .placement import (
    pave_yards,
    place_backdrop,
    place_backyard_buildings,
    place_buildings,
    place_lamps,
    place_parked,
    place_vegetation,
)
from .roads import RoadNetwork, make_network
from .textures import NoiseTexture, make_noise_texture

__all__ = ["World", "generate_world"]


@dataclass
class World:
    """Everything the renderer needs.

    Attributes:
        seed: the generator seed.
        config: the SimConfig used.
        network: streets.
        ground: material raster (buildings' footprints included).
        static: static primitives (buildings, trees, hedges, lamps, parked vehicles).
        static_footprints: BEV footprints of parked vehicles.
        agents: moving objects.
        ego: the ego vehicle's route and speed profile.
        texture: the shared noise texture.
    """

    seed: int
    config: SimConfig
    network: RoadNetwork
    ground: GroundRaster
    static: Prims
    static_footprints: Footprints
    agents: list[Agent]
    ego: EgoPlan
    texture: NoiseTexture

    def dynamic_at(self, t_s: float, near_xy: np.ndarray | None = None, radius_m: float = np.inf) -> tuple[Prims, Footprints]:
        """Agents at time ``t_s``: primitives of those within ``radius_m`` of ``near_xy`` (object
        ids after the static ones) and the footprints of all."""
        first = int(self.static.obj.max()) + 1 if len(self.static) else 0
        return agents_at(self.agents, t_s, first, near_xy, radius_m)

    def footprints_at(self, t_s: float) -> Footprints:
        """Footprints of everything that moves or is parked, at time ``t_s``."""
        return Footprints.concat([self.static_footprints, agents_at(self.agents, t_s, 0, np.zeros(2), 0.0)[1]])


def _number(parts: list[Prims], first: int) -> tuple[Prims, int]:
    for k, p in enumerate(parts):
        p.obj[:] = first + k
    return Prims.concat(parts), first + len(parts)


def generate_world(seed: int, config: SimConfig | None = None, cache: bool = True) -> World:
    """Build the town for ``seed`` (deterministic: same seed and config, same world).

    The last two worlds are cached per ``(seed, config)`` (generation takes seconds); treat
    a World as read-only, or pass ``cache=False`` for a private copy.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    cfg = config or SimConfig()
    if cache:
        return _cached_world(int(seed), cfg)
    return _build_world(int(seed), cfg)


@lru_cache(maxsize=2)
def _cached_world(seed: int, cfg: SimConfig) -> World:
    return _build_world(seed, cfg)


def _build_world(seed: int, cfg: SimConfig) -> World:
    rngs = [np.random.default_rng([int(seed), k]) for k in range(8)]
    net = make_network(rngs[0], cfg.town)
    ground = build_ground(net, rngs[1], cfg.town)
    buildings, hedges = place_buildings(net, ground, rngs[2], cfg.town)
    buildings += place_backyard_buildings(net, ground, rngs[2], cfg.town)
    pave_yards(ground, buildings, rngs[2], cfg.town)
    trees = place_vegetation(net, ground, rngs[3], cfg.town) + place_backdrop(ground, rngs[3], cfg.town.backdrop_rows)
    lamps = place_lamps(net, rngs[4], cfg.town)
    parked, parked_fp = place_parked(net, ground, rngs[5], cfg.population, cfg.town.lane_width_m)
    static, _ = _number(buildings + hedges + trees + lamps + parked, 0)
    ego = make_ego_plan(net, rngs[6], cfg.drive, cfg.population.horizon_s)
    agents = make_agents(net, ego, rngs[7], cfg.population)
    texture = make_noise_texture(int(seed) * 7919 + 17)
    return World(int(seed), cfg, net, ground, static, parked_fp, agents, ego, texture)
