"""Road network of the town: a jittered street grid with T-junctions and curved streets.

World (odom) frame: x east, y north, z up, metres; the ground is z = 0. Each ``Road`` is one
graph edge with a dense centre polyline (1 m spacing) and its cross-section. Routes are random
walks over the graph (no U-turns), offset into the right-hand lane and smoothed into a
drivable path (:class:`Path`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import TownConfig

__all__ = ["Road", "RoadNetwork", "Path", "make_network", "random_route", "polyline_path", "resample"]


@dataclass
class Road:
    """One street between two intersections.

    Attributes:
        a, b: node indices at the start/end.
        pts: (N, 2) centre polyline from node a to node b, about 1 m spacing.
        half_road_m: curb-to-centre distance (lane + optional parking lane).
        parking: whether parking lanes line both curbs.
        verge_m: grass strip between curb and sidewalk (0 = none).
        sidewalk_m: sidewalk width.
    """

    a: int
    b: int
    pts: np.ndarray
    half_road_m: float
    parking: bool
    verge_m: float
    sidewalk_m: float

    def __post_init__(self) -> None:
        self.s_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.pts, axis=0), axis=1))])

    @property
    def outer_m(self) -> float:
        """Centre-to-lot distance (outer edge of the sidewalk)."""
        return self.half_road_m + self.verge_m + self.sidewalk_m

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])


@dataclass
class RoadNetwork:
    nodes: np.ndarray  # (Nn, 2) intersection positions
    roads: list[Road]
    lane_width_m: float

    def __post_init__(self) -> None:
        self._incident: dict[int, list[tuple[int, bool]]] = {i: [] for i in range(len(self.nodes))}
        for i, r in enumerate(self.roads):
            self._incident[r.a].append((i, True))
            self._incident[r.b].append((i, False))
        self._lanes: dict[tuple[int, bool, float], np.ndarray] = {}

    def incident(self, node: int) -> list[tuple[int, bool]]:
        """(road index, leaves forward from ``node``) of every road at ``node``."""
        return list(self._incident[node])

    def lane_line(self, road: int, forward: bool, lateral_m: float) -> np.ndarray:
        """Polyline (N, 2) at 1 m spacing, ``lateral_m`` right of the centre line in the driving direction (cached)."""
        key = (road, forward, float(lateral_m))
        if key not in self._lanes:
            p = self.roads[road].pts if forward else self.roads[road].pts[::-1]
            p = resample(p, 1.0)
            self._lanes[key] = p - normals_left(p) * lateral_m
        return self._lanes[key]

    def node_clearance_m(self, node: int) -> float:
        """Largest outer half-width of the roads meeting at ``node`` (intersection radius)."""
        return max(self.roads[i].outer_m for i, _ in self.incident(node))


@dataclass
class Path:
    """A smooth path resampled at ``step_m``: points (N, 2), unit tangents (N, 2), arc length (N,)."""

    pts: np.ndarray
    tangents: np.ndarray
    s_m: np.ndarray
    curvature: np.ndarray

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def at(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 2) and headings (N,) rad at arc lengths ``s_m`` (clamped to the path)."""
        s = np.clip(np.asarray(s_m, dtype=np.float64), 0.0, self.s_m[-1])
        i = np.clip(np.searchsorted(self.s_m, s, side="right") - 1, 0, len(self.s_m) - 2)
        f = ((s - self.s_m[i]) / np.maximum(self.s_m[i + 1] - self.s_m[i], 1e-12))[..., None]
        xy = self.pts[i] * (1 - f) + self.pts[i + 1] * f
        tan = self.tangents[i] * (1 - f) + self.tangents[i + 1] * f
        return xy, np.arctan2(tan[..., 1], tan[..., 0])


def resample(pts: np.ndarray, step_m: float) -> np.ndarray:
    """Polyline (N, 2) resampled at equal arc-length steps (end point kept)."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    pts = pts[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    n = max(int(np.ceil(s[-1] / step_m)), 1)
    si = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(si, s, pts[:, 0]), np.interp(si, s, pts[:, 1])], axis=1)


def normals_left(pts: np.ndarray) -> np.ndarray:
    """Unit left normals (N, 2) of a polyline (central differences)."""
    t = np.gradient(pts, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-9)
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def _edge_polyline(pa: np.ndarray, pb: np.ndarray, rng: np.random.Generator, cfg: TownConfig) -> np.ndarray:
    n = max(int(np.linalg.norm(pb - pa)), 2)
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    pts = pa + s * (pb - pa)
    if rng.random() < cfg.curved_edge_prob:
        d = (pb - pa) / np.linalg.norm(pb - pa)
        nrm = np.array([-d[1], d[0]])
        amp = rng.uniform(*cfg.curve_amplitude_m) * rng.choice([-1.0, 1.0])
        shape = np.sin(np.pi * s) if rng.random() < 0.6 else np.sin(2 * np.pi * s) * 0.7  # C or S bend
        pts = pts + amp * shape * nrm
    return pts


def _connected(num_nodes: int, edges: list[tuple[int, int]]) -> bool:
    adj: dict[int, list[int]] = {i: [] for i in range(num_nodes)}
    for a, b in edges:
        adj[a].append(b)
        adj[b].append(a)
    seen = {0}
    stack = [0]
    while stack:
        for j in adj[stack.pop()]:
            if j not in seen:
                seen.add(j)
                stack.append(j)
    return len(seen) == num_nodes


def make_network(rng: np.random.Generator, cfg: TownConfig) -> RoadNetwork:
    """Seeded street grid; drops edges (T-junctions) while every node keeps degree >= 2."""
    nx, ny = cfg.nodes_xy
    if nx < 2 or ny < 2:
        raise ValueError(f"town.nodes_xy must be at least (2, 2), got {cfg.nodes_xy}")
    xs = np.concatenate([[0.0], np.cumsum(rng.uniform(*cfg.block_m, size=nx - 1))])
    ys = np.concatenate([[0.0], np.cumsum(rng.uniform(*cfg.block_m, size=ny - 1))])
    nodes = np.array([[x, y] for y in ys for x in xs]) + rng.uniform(-1, 1, size=(nx * ny, 2)) * cfg.node_jitter_m
    idx = lambda i, j: j * nx + i  # noqa: E731
    edges = [(idx(i, j), idx(i + 1, j)) for j in range(ny) for i in range(nx - 1)]
    edges += [(idx(i, j), idx(i, j + 1)) for j in range(ny - 1) for i in range(nx)]
    for e in list(edges):
        if rng.random() >= cfg.drop_edge_prob:
            continue
        trial = [x for x in edges if x != e]
        deg = np.bincount(np.array(trial).ravel(), minlength=nx * ny)
        if deg.min() >= 2 and _connected(nx * ny, trial):
            edges = trial
    roads = []
    for a, b in edges:
        parking = bool(rng.random() < cfg.parking_prob)
        verge = float(rng.uniform(*cfg.verge_m)) if rng.random() < cfg.verge_prob else 0.0
        half = cfg.lane_width_m + (cfg.parking_lane_m if parking else 0.0)
        pts = _edge_polyline(nodes[a], nodes[b], rng, cfg)
        roads.append(Road(a, b, pts, half, parking, verge, float(rng.uniform(*cfg.sidewalk_m))))
    return RoadNetwork(nodes, roads, cfg.lane_width_m)


def random_route(net: RoadNetwork, rng: np.random.Generator, min_length_m: float, start: tuple[int, bool] | None = None) -> list[tuple[int, bool]]:
    """Random walk over roads (road index, forward?) of at least ``min_length_m``; no U-turns."""
    if start is None:
        start = (int(rng.integers(len(net.roads))), bool(rng.random() < 0.5))
    route = [start]
    total = net.roads[start[0]].length_m
    while total < min_length_m:
        ri, fwd = route[-1]
        node = net.roads[ri].b if fwd else net.roads[ri].a
        options = [(j, f) for j, f in net.incident(node) if j != ri]
        if not options:
            options = [(ri, not fwd)]
        # Prefer going straight a bit: weight by alignment of directions.
        d_in = _end_dir(net.roads[ri], fwd)
        w = np.array([1.0 + 1.5 * max(0.0, float(np.dot(d_in, _start_dir(net.roads[j], f)))) for j, f in options])
        route.append(options[int(rng.choice(len(options), p=w / w.sum()))])
        total += net.roads[route[-1][0]].length_m
    return route


def _start_dir(road: Road, fwd: bool) -> np.ndarray:
    p = road.pts if fwd else road.pts[::-1]
    d = p[min(5, len(p) - 1)] - p[0]
    return d / np.linalg.norm(d)


def _end_dir(road: Road, fwd: bool) -> np.ndarray:
    p = road.pts if fwd else road.pts[::-1]
    d = p[-1] - p[max(len(p) - 6, 0)]
    return d / np.linalg.norm(d)


def polyline_path(net: RoadNetwork, route: list[tuple[int, bool]], lateral_m: float, smooth_m: float = 14.0, step_m: float = 0.25) -> Path:
    """Drivable path along ``route``: ``lateral_m`` right of the centre line, corners smoothed.

    Offsets are applied per road (so the lane stays parallel to its curb) and the joined
    polyline is smoothed by three passes of a ``smooth_m`` box filter (continuous curvature;
    right-angle corners become turns of about 8-10 m radius).
    """
    parts = [net.lane_line(ri, fwd, lateral_m) for ri, fwd in route]
    pts = np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])
    pts = resample(pts, step_m)
    k = max(int(round(smooth_m / step_m)), 1) | 1
    if len(pts) > 2 * k:
        pad = k // 2
        ker = np.ones(k) / k
        for _ in range(3):  # three box passes ~ a smooth (C2) kernel: continuous curvature
            ext = np.concatenate([2 * pts[:1] - pts[pad:0:-1], pts, 2 * pts[-1:] - pts[-2:-pad - 2:-1]])
            pts = np.stack([np.convolve(ext[:, 0], ker, mode="valid"), np.convolve(ext[:, 1], ker, mode="valid")], axis=1)
    pts = resample(pts, step_m)
    tan = np.gradient(pts, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-9)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    heading = np.unwrap(np.arctan2(tan[:, 1], tan[:, 0]))
    curv = np.gradient(heading, s) if len(s) > 1 else np.zeros_like(s)
    return Path(pts, tan, s, curv)
