"""Moving things: the ego plan and the agents (cars, trucks, pedestrians, cyclists).

Each agent follows its own path at its own constant speed: vehicles drive random routes in
the right-hand lane, pedestrians and cyclists walk/ride back and forth along one sidewalk.
Agents whose trajectories would collide with the ego or an earlier agent within the horizon
are dropped (collision check on circle covers at 10 Hz), so the camera never ends up inside
another vehicle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .config import DriveConfig, PopulationConfig
from .objects import Footprints, Prims, car_template, cyclist_template, person_template, truck_template
from .roads import Path, RoadNetwork, normals_left, polyline_path, random_route, resample

__all__ = ["Agent", "EgoPlan", "make_ego_plan", "make_agents", "agents_at"]

_VISIBLE_M = 110.0  # agent-agent collisions farther than this from the ego are allowed (never rendered)


@dataclass
class Agent:
    prims: Prims  # template in the object frame
    half_len_m: float
    half_wid_m: float
    path: Path
    speed_mps: float
    s0_m: float
    pingpong: bool
    on_road: bool

    def pose_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (T, 2) and headings (T,) at times ``t_s`` (T,)."""
        u = self.s0_m + self.speed_mps * np.asarray(t_s, dtype=np.float64)
        if not self.pingpong:
            return self.path.at(u)
        L = self.path.length_m
        m = np.mod(u, 2 * L)
        back = m > L
        xy, yaw = self.path.at(np.where(back, 2 * L - m, m))
        return xy, yaw + np.where(back, np.pi, 0.0)

    def circles(self) -> tuple[np.ndarray, float]:
        """Offsets (K,) along the heading and radius of the circles that cover the footprint."""
        hl, hw = self.half_len_m, self.half_wid_m
        k = max(int(np.ceil(hl / max(hw, 1e-3))), 1)
        return np.linspace(-(hl - hw), hl - hw, k) if k > 1 else np.zeros(1), hw + 0.25


@dataclass
class EgoPlan:
    """Ego path and its speed profile as a time table (100 Hz) of arc length."""

    path: Path
    t_s: np.ndarray
    s_m: np.ndarray
    half_len_m: float = 2.3
    half_wid_m: float = 0.95
    body_offset_m: float = 1.35  # footprint centre ahead of base_link

    def pose_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """base_link positions (T, 2) and headings (T,) at times ``t_s``."""
        s = np.interp(np.asarray(t_s, dtype=np.float64), self.t_s, self.s_m)
        return self.path.at(s)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


def make_ego_plan(net: RoadNetwork, rng: np.random.Generator, cfg: DriveConfig, horizon_s: float) -> EgoPlan:
    """Random route in the right-hand lane, speed in ``cfg.speed_mps`` (slower in curves)."""
    v_lo, v_hi = cfg.speed_mps
    route = random_route(net, rng, v_hi * horizon_s + 200.0)
    path = polyline_path(net, route, net.lane_width_m / 2)
    s = path.s_m
    # A slowly varying cruise speed, capped by the lateral acceleration in curves.
    cruise = np.full_like(s, 0.5 * (v_lo + v_hi))
    for wl in (180.0, 75.0):
        cruise += 0.25 * (v_hi - v_lo) * np.sin(2 * np.pi * s / wl * rng.uniform(0.8, 1.2) + rng.uniform(0, 2 * np.pi))
    kappa = np.abs(path.curvature)
    v = np.minimum(cruise, np.sqrt(cfg.max_lateral_accel_mps2 / np.maximum(kappa, 1e-6)))
    win = max(int(30.0 / max(s[1] - s[0], 1e-3)), 1)
    ker = np.ones(win) / win
    for _ in range(2):  # gentle acceleration: the speed limit of a curve is reached beforehand
        v = np.minimum(v, np.convolve(np.pad(v, (win // 2, win - 1 - win // 2), mode="edge"), ker, mode="valid"))
    v = np.clip(v, v_lo, v_hi)
    # Time of arrival at each arc length (trapezoid rule on dt = ds / v), inverted on a 100 Hz table.
    t_of_s = np.concatenate([[0.0], np.cumsum(np.diff(s) * 0.5 * (1.0 / v[1:] + 1.0 / v[:-1]))])
    t = np.arange(0.0, min(horizon_s, t_of_s[-1]) + 1e-9, 0.01)
    s_tab = np.interp(t, t_of_s, s)
    return EgoPlan(path, t, s_tab)


def _sidewalk_path(net: RoadNetwork, rng: np.random.Generator, offset_fn) -> Path:
    road = net.roads[int(rng.integers(len(net.roads)))]
    side = rng.choice([-1.0, 1.0])
    pts = resample(road.pts, 1.0)
    s = np.arange(len(pts), dtype=np.float64)
    a, b = net.node_clearance_m(road.a) + 1.0, s[-1] - net.node_clearance_m(road.b) - 1.0
    keep = (s >= a) & (s <= b)
    if keep.sum() < 6:
        keep[:] = True
    pts = pts[keep]
    line = pts + side * normals_left(pts) * offset_fn(road)
    return polyline_path_from_points(line)


def polyline_path_from_points(pts: np.ndarray) -> Path:
    pts = resample(pts, 0.25)
    tan = np.gradient(pts, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-9)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return Path(pts, tan, s, np.zeros_like(s))


def _trajectory_circles(xy: np.ndarray, yaw: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    d = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)  # (T, 2)
    return xy[:, None, :] + offsets[None, :, None] * d[:, None, :]  # (T, K, 2)


def make_agents(net: RoadNetwork, ego: EgoPlan, rng: np.random.Generator, cfg: PopulationConfig) -> list[Agent]:
    """Seeded agents, dropping any whose trajectory collides within ``cfg.horizon_s``."""
    t = np.arange(0.0, cfg.horizon_s, 0.1)
    exy, eyaw = ego.pose_at(t)
    ego_c = _trajectory_circles(exy, eyaw, np.array([ego.body_offset_m - 1.4, ego.body_offset_m, ego.body_offset_m + 1.4]))
    walk_step = 3  # walkers are slow: check them at 0.3 s (with a wider margin)
    pools = {True: _Pool(len(t)), False: _Pool(len(t[::walk_step]))}  # road / sidewalk
    ego_centre = exy + ego.body_offset_m * np.stack([np.cos(eyaw), np.sin(eyaw)], 1)
    pools[True].add(ego_centre, ego.half_len_m + 0.3, ego_c, ego.half_wid_m + 0.3, always=True)
    lane = net.lane_width_m
    plan = [("truck", cfg.moving_trucks), ("car", cfg.moving_cars), ("cyclist", cfg.cyclists), ("person", cfg.pedestrians)]
    agents: list[Agent] = []
    for kind, count in plan:
        made = 0
        for _ in range(count * 4):
            if made >= count:
                break
            if kind in ("car", "truck"):
                tpl, (L, W) = (car_template if kind == "car" else truck_template)(rng)
                speed = rng.uniform(*(cfg.car_speed_mps if kind == "car" else cfg.truck_speed_mps))
                path = polyline_path(net, random_route(net, rng, speed * cfg.horizon_s + 100.0), lane / 2)
                agent = Agent(tpl, L / 2, W / 2, path, speed, float(rng.uniform(0, 60)), False, True)
            elif kind == "person":
                tpl, (L, W) = person_template(rng)
                off = rng.uniform(0.45, 0.95)
                path = _sidewalk_path(net, rng, lambda r, off=off: r.outer_m - off)
                agent = Agent(tpl, 0.25, 0.25, path, rng.uniform(*cfg.walk_speed_mps), float(rng.uniform(0, 400)), True, False)
            else:
                tpl, (L, W) = cyclist_template(rng)
                path = _sidewalk_path(net, rng, lambda r: r.half_road_m + r.verge_m + 1.0)
                agent = Agent(tpl, L / 2, W / 2, path, rng.uniform(*cfg.cycle_speed_mps), float(rng.uniform(0, 400)), True, False)
            offs, rad = agent.circles()
            reach = agent.half_len_m + 0.25
            pool = pools[agent.on_road]
            tt, exy_t = (t, exy) if agent.on_road else (t[::walk_step], exy[::walk_step])
            if not agent.on_road:
                rad += 0.2
            for attempt in range(4):  # a later start along the same path may avoid the conflict
                if attempt:
                    agent.s0_m += float(rng.uniform(20.0, 120.0))
                xy, yaw = agent.pose_at(tt)
                seen = (xy[:, 0] - exy_t[:, 0]) ** 2 + (xy[:, 1] - exy_t[:, 1]) ** 2 < _VISIBLE_M**2  # collisions far away are never seen
                if not pool.collides(xy, reach, lambda xy=xy, yaw=yaw, offs=offs: _trajectory_circles(xy, yaw, offs), rad, seen):
                    pool.add(xy, reach, _trajectory_circles(xy, yaw, offs), rad)
                    agents.append(agent)
                    made += 1
                    break
    return agents


class _Pool:
    """Accepted trajectories of one domain (road or sidewalk) for collision checks."""

    def __init__(self, T: int) -> None:
        self.centres = np.zeros((T, 0, 2))
        self.reach = np.zeros(0)
        self.always = np.zeros(0, bool)
        self.circles: list[tuple[np.ndarray, float]] = []

    def add(self, xy: np.ndarray, reach: float, circles: np.ndarray, rad: float, always: bool = False) -> None:
        self.centres = np.concatenate([self.centres, xy[:, None, :]], axis=1)
        self.reach = np.append(self.reach, reach)
        self.always = np.append(self.always, always)
        self.circles.append((circles, rad))

    def collides(self, xy: np.ndarray, reach: float, circles_fn: Callable[[], np.ndarray], rad: float, seen: np.ndarray) -> bool:
        """Whether a trajectory comes closer to an accepted one than their circle covers allow.

        Only times in ``seen`` (T,) count, except against entries added with ``always`` (the ego).
        """
        if not len(self.reach):
            return False
        d2 = (self.centres[..., 0] - xy[:, None, 0]) ** 2 + (self.centres[..., 1] - xy[:, None, 1]) ** 2  # (T, M)
        near = (d2 < (self.reach + reach)[None, :] ** 2) & (seen[:, None] | self.always[None, :])
        if not np.any(near):
            return False
        circ = circles_fn()
        for m in np.flatnonzero(near.any(axis=0)):
            rows = near[:, m]
            oc, orad = self.circles[m]
            a, b = circ[rows][:, :, None, :], oc[rows][:, None, :, :]
            dd = (a[..., 0] - b[..., 0]) ** 2 + (a[..., 1] - b[..., 1]) ** 2
            if np.any(dd < (rad + orad) ** 2):
                return True
        return False


def agents_at(agents: list[Agent], t_s: float, first_obj_id: int, near_xy: np.ndarray | None = None,
              radius_m: float = np.inf) -> tuple[Prims, Footprints]:
    """World primitives (only of agents within ``radius_m`` of ``near_xy``) and footprints (all) at ``t_s``."""
    if not agents:
        return Prims.empty(), Footprints.concat([])
    tt = np.array([float(t_s)])
    poses = [a.pose_at(tt) for a in agents]
    xy = np.concatenate([p[0] for p in poses])
    yaw = np.concatenate([p[1] for p in poses])
    fps = Footprints(xy, yaw, np.array([a.half_len_m for a in agents]), np.array([a.half_wid_m for a in agents]),
                     np.array([a.prims.fv_class[0] for a in agents], np.uint8))
    prims = []
    keep = np.ones(len(agents), bool) if near_xy is None else np.sum((xy - near_xy) ** 2, axis=1) < radius_m**2
    for k in np.flatnonzero(keep):
        p = agents[k].prims.placed(xy[k:k + 1], yaw[k:k + 1])
        p.obj[:] = first_obj_id + k
        prims.append(p)
    return Prims.concat(prims), fps
