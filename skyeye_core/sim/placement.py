"""Static scenery placed along the streets: buildings, trees, hedges, lamp posts, parked vehicles.

Each placer checks the ground raster (buildings only on lawn, trees clear of facades, parked
cars on the road) and writes building footprints back into it, so the BEV ground truth reads
buildings from the raster.
"""

from __future__ import annotations

import cv2
import numpy as np

from .config import PopulationConfig, TownConfig
from .ground import FOOTPRINT, FORECOURT, LAWN, ROAD, SIDEWALK, VERGE, GroundRaster
from .objects import BOX, CYLINDER, ELLIPSOID, Footprints, Material, Prims, bike_template, car_template, prims_from_rows
from .roads import Road, RoadNetwork

__all__ = ["place_buildings", "place_backyard_buildings", "pave_yards", "place_vegetation", "place_backdrop", "place_lamps", "place_parked",
           "side_frame"]

_PLASTER = np.array([
    (0.82, 0.78, 0.70), (0.75, 0.72, 0.68), (0.86, 0.84, 0.80), (0.70, 0.55, 0.45), (0.62, 0.62, 0.62),
    (0.78, 0.70, 0.55), (0.55, 0.38, 0.30), (0.88, 0.86, 0.75), (0.60, 0.65, 0.70), (0.72, 0.60, 0.52),
], np.float32)


def side_frame(road: Road, s_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Point (2,), left normal (2,) and heading (rad) of a road's centre line at arc length ``s_m``."""
    seg = np.linalg.norm(np.diff(road.pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    sm = float(np.clip(s_m, 0.0, s[-1]))
    p = np.array([np.interp(sm, s, road.pts[:, 0]), np.interp(sm, s, road.pts[:, 1])])
    i = int(np.clip(np.searchsorted(s, sm) - 1, 0, len(seg) - 1))
    d = (road.pts[i + 1] - road.pts[i]) / max(seg[i], 1e-9)
    return p, np.array([-d[1], d[0]]), float(np.arctan2(d[1], d[0]))


def _rect(center: np.ndarray, yaw: float, half_len: float, half_wid: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    ax, ay = np.array([c, s]) * half_len, np.array([-s, c]) * half_wid
    return np.array([center + ax + ay, center - ax + ay, center - ax - ay, center + ax - ay])


def _box(center_xy, z0, yaw, half_len, half_wid, height, material, cls, colour, param) -> Prims:
    p = prims_from_rows([(BOX, (center_xy[0], center_xy[1], z0 + height / 2), (half_len, half_wid, height / 2), material, cls, colour, param)])
    p.yaw[:] = yaw
    return p


def place_buildings(net: RoadNetwork, ground: GroundRaster, rng: np.random.Generator, cfg: TownConfig) -> tuple[list[Prims], list[Prims]]:
    """Buildings (and hedges in front of some) along both sides of every road."""
    buildings, hedges = [], []
    for road in net.roads:
        length = road.length_m
        for side in (-1.0, 1.0):
            s = net.node_clearance_m(road.a) + rng.uniform(0.5, 3.0)
            end = length - net.node_clearance_m(road.b) - 0.5
            while s < end - cfg.building_width_m[0]:
                w = min(rng.uniform(*cfg.building_width_m), end - s)
                if rng.random() < cfg.empty_lot_prob:
                    s += w
                    continue
                d = rng.uniform(*cfg.building_depth_m)
                setback = rng.uniform(*cfg.building_setback_m)
                p, n, yaw = side_frame(road, s + w / 2)
                front = road.outer_m + setback
                centre = p + side * n * (front + d / 2)
                probe = _rect(centre, yaw, w / 2 + 0.3, d / 2 + 0.3)
                vals = ground.polygon_values(probe)
                if vals.size == 0 or np.any(vals != LAWN):
                    s += 3.0
                    continue
                floors = int(rng.integers(cfg.building_floors[0], cfg.building_floors[1] + 1))
                fh = rng.uniform(*cfg.floor_height_m)
                height = floors * fh + rng.uniform(0.3, 1.2)
                colour = _PLASTER[rng.integers(len(_PLASTER))] * rng.uniform(0.85, 1.08)
                param = (rng.uniform(2.3, 3.8), fh)
                parts = [(centre, w / 2, d / 2, height)]
                if rng.random() < cfg.l_shape_prob:  # a wing at the back of one end
                    ww, wd = w * rng.uniform(0.3, 0.5), rng.uniform(5.0, 10.0)
                    t = np.array([np.cos(yaw), np.sin(yaw)])
                    wc = centre + rng.choice([-1.0, 1.0]) * t * (w / 2 - ww / 2) + side * n * (d / 2 + wd / 2 - 0.01)
                    wv = ground.polygon_values(_rect(wc, yaw, ww / 2 + 0.3, wd / 2 + 0.3))
                    if wv.size and np.all((wv == LAWN) | (wv == FOOTPRINT)):
                        parts.append((wc, ww / 2, wd / 2, max(height - fh * rng.integers(0, 2), fh + 0.5)))
                for c, hl, hw, h in parts:
                    ground.fill_polygon(_rect(c, yaw, hl, hw), FOOTPRINT)
                    buildings.append(_box(c, 0.0, yaw, hl, hw, h, Material.FACADE, "building", colour, param))
                yard_c = p + side * n * (road.outer_m + setback / 2)
                if setback > 0.8 and rng.random() < cfg.forecourt_prob:
                    ground.fill_polygon(_rect(yard_c, yaw, w / 2, setback / 2), FORECOURT)
                elif setback > 1.6 and rng.random() < cfg.hedge_prob:
                    hc = p + side * n * (road.outer_m + 0.5)
                    hedges.append(_box(hc, 0.0, yaw, w / 2 - 0.5, 0.35, rng.uniform(0.8, 1.4), Material.HEDGE, "vegetation",
                                       (0.18, 0.32, 0.12), 0.0))
                s += w + rng.uniform(*cfg.building_gap_m)
    return buildings, hedges


def place_backyard_buildings(net: RoadNetwork, ground: GroundRaster, rng: np.random.Generator, cfg: TownConfig) -> list[Prims]:
    """Second-row buildings inside the blocks, aligned with the nearest street, clear of everything."""
    pts = np.concatenate([r.pts for r in net.roads])
    heads = np.concatenate([np.arctan2(*np.gradient(r.pts, axis=0)[:, ::-1].T) for r in net.roads])
    lo, hi = pts.min(0) - cfg.margin_m * 0.6, pts.max(0) + cfg.margin_m * 0.6
    blocks = (cfg.nodes_xy[0] + 1) * (cfg.nodes_xy[1] + 1)
    out: list[Prims] = []
    for _ in range(cfg.backyard_buildings_per_block * blocks * 6):
        if len(out) >= cfg.backyard_buildings_per_block * blocks:
            break
        xy = rng.uniform(lo, hi)
        yaw = float(heads[np.argmin(np.sum((pts - xy) ** 2, axis=1))])
        w, d = rng.uniform(*cfg.building_width_m), rng.uniform(*cfg.building_depth_m)
        vals = ground.polygon_values(_rect(xy, yaw, w / 2 + 2.5, d / 2 + 2.5))
        if vals.size == 0 or np.any(vals != LAWN):
            continue
        fh = rng.uniform(*cfg.floor_height_m)
        height = int(rng.integers(cfg.building_floors[0], cfg.building_floors[1] + 2)) * fh + rng.uniform(0.3, 1.2)
        ground.fill_polygon(_rect(xy, yaw, w / 2, d / 2), FOOTPRINT)
        colour = _PLASTER[rng.integers(len(_PLASTER))] * rng.uniform(0.85, 1.08)
        out.append(_box(xy, 0.0, yaw, w / 2, d / 2, height, Material.FACADE, "building", colour, (rng.uniform(2.3, 3.8), fh)))
    return out


def pave_yards(ground: GroundRaster, buildings: list[Prims], rng: np.random.Generator, cfg: TownConfig) -> None:
    """Paved yards, driveways and courtyards (sidewalk class) around most buildings, over lawn only."""
    mask = np.zeros_like(ground.data)
    for b in buildings:
        if rng.random() >= cfg.paved_yard_prob:
            continue
        m = rng.uniform(*cfg.paved_yard_m)
        ground.fill_polygon(_rect(b.center[0, :2], float(b.yaw[0]), b.half[0, 0] + m, b.half[0, 1] + m), 255, target=mask)
    lawn = cv2.compare(ground.data, LAWN, cv2.CMP_EQ)
    ground.data[cv2.bitwise_and(lawn, mask) > 0] = FORECOURT


def place_backdrop(ground: GroundRaster, rng: np.random.Generator, rows: int) -> list[Prims]:
    """Rows of trees along the edge of the town (a forest edge instead of an empty horizon)."""
    h, w = ground.data.shape
    lo = np.array([ground.x0_m, ground.y0_m])
    size = np.array([w, h]) * ground.res_m
    trees = []
    for k in range(rows):
        inset = 7.0 + 6.0 * k
        corners = np.array([lo + inset, lo + [size[0] - inset, inset], lo + size - inset, lo + [inset, size[1] - inset], lo + inset])
        for a, b in zip(corners[:-1], corners[1:]):
            n = int(np.linalg.norm(b - a) / rng.uniform(5.0, 7.0))
            for f in np.linspace(0.0, 1.0, n, endpoint=False) + rng.uniform(0, 1.0 / max(n, 1)):
                xy = a + f * (b - a) + rng.normal(0.0, 1.2, 2)
                core = ground.polygon_values(_rect(xy, 0.0, 1.0, 1.0))
                if core.size and np.all(core == LAWN):
                    trees.append(_tree(xy, rng, big=True))
    return trees


def _tree(xy: np.ndarray, rng: np.random.Generator, big: bool = False) -> Prims:
    r = rng.uniform(3.0, 4.5) if big else rng.uniform(1.8, 3.4)
    rz = r * rng.uniform(0.85, 1.25) * (1.3 if big else 1.0)
    trunk_h = rng.uniform(2.2, 3.5)
    green = np.array([rng.uniform(0.18, 0.3), rng.uniform(0.33, 0.45), rng.uniform(0.1, 0.18)], np.float32)
    rows = [
        (CYLINDER, (xy[0], xy[1], trunk_h / 2 + 0.5), (rng.uniform(0.12, 0.22),) * 2 + (trunk_h / 2 + 0.5,), Material.TRUNK, "vegetation", (0.33, 0.26, 0.2), 0.0),
        (ELLIPSOID, (xy[0], xy[1], trunk_h + rz * 0.85), (r, r, rz), Material.FOLIAGE, "vegetation", green, 0.0),
    ]
    return prims_from_rows(rows)


def place_vegetation(net: RoadNetwork, ground: GroundRaster, rng: np.random.Generator, cfg: TownConfig) -> list[Prims]:
    """Street trees on the verges and trees scattered over the lawns."""
    trees: list[Prims] = []
    spots: list[np.ndarray] = []
    for road in net.roads:
        if road.verge_m <= 0:
            continue
        for side in (-1.0, 1.0):
            s = net.node_clearance_m(road.a) + rng.uniform(3.0, 8.0)
            while s < road.length_m - net.node_clearance_m(road.b) - 3.0:
                p, n, _ = side_frame(road, s)
                xy = p + side * n * (road.half_road_m + road.verge_m / 2)
                if ground.lookup(xy[:1], xy[1:])[0] == VERGE:
                    trees.append(_tree(xy, rng))
                    spots.append(xy)
                s += rng.uniform(*cfg.tree_spacing_m)
    lo = np.array([ground.x0_m, ground.y0_m])
    hi = lo + np.array(ground.data.shape[::-1]) * ground.res_m
    blocks = (cfg.nodes_xy[0] + 1) * (cfg.nodes_xy[1] + 1)
    want, tries = cfg.lot_trees_per_block * blocks, 0
    placed = 0
    while placed < want and tries < want * 20:
        tries += 1
        xy = rng.uniform(lo, hi)
        if spots and np.min(np.linalg.norm(np.array(spots) - xy, axis=1)) < 4.0:
            continue
        circ = xy + 3.5 * np.stack([np.cos(np.linspace(0, 2 * np.pi, 12)), np.sin(np.linspace(0, 2 * np.pi, 12))], 1)
        vals = ground.polygon_values(circ)
        core = ground.polygon_values(xy + (circ - xy) * 0.3)
        if vals.size == 0 or np.any(vals == FOOTPRINT) or np.any(vals == ROAD) or np.any(core != LAWN):
            continue
        trees.append(_tree(xy, rng))
        spots.append(xy)
        placed += 1
    return trees


def place_lamps(net: RoadNetwork, rng: np.random.Generator, cfg: TownConfig) -> list[Prims]:
    """Street lamps (unlabelled, 255) at the curb side of the sidewalk."""
    lamps = []
    for road in net.roads:
        for side in (-1.0, 1.0):
            s = net.node_clearance_m(road.a) + rng.uniform(2.0, cfg.lamp_spacing_m)
            while s < road.length_m - net.node_clearance_m(road.b) - 2.0:
                p, n, yaw = side_frame(road, s)
                off = road.half_road_m + road.verge_m + 0.35
                xy = p + side * n * off
                arm = p + side * n * (off - 0.7)
                rows = [(CYLINDER, (xy[0], xy[1], 3.3), (0.07, 0.07, 3.3), Material.POLE, None, (0.35, 0.36, 0.38), 0.0),
                        (BOX, (arm[0], arm[1], 6.5), (0.75, 0.06, 0.06), Material.POLE, None, (0.35, 0.36, 0.38), 0.0)]
                lamp = prims_from_rows(rows)
                lamp.yaw[1] = yaw + np.pi / 2
                lamps.append(lamp)
                s += cfg.lamp_spacing_m
    return lamps


def place_parked(net: RoadNetwork, ground: GroundRaster, rng: np.random.Generator, cfg: PopulationConfig, lane_m: float) -> tuple[list[Prims], Footprints]:
    """Cars in the parking lanes and a few bicycles on the sidewalks; returns prims and footprints."""
    prims, fps = [], []
    for road in net.roads:
        if not road.parking:
            continue
        for side in (-1.0, 1.0):
            s = net.node_clearance_m(road.a) + rng.uniform(4.0, 8.0)
            while s < road.length_m - net.node_clearance_m(road.b) - 9.0:
                tpl, (L, W) = car_template(rng)
                s += L / 2
                if rng.random() >= cfg.parked_skip_prob:
                    p, n, yaw = side_frame(road, s)
                    xy = p + side * n * (road.half_road_m - (road.half_road_m - lane_m) / 2 + rng.uniform(-0.12, 0.12))
                    yaw_c = yaw + (0.0 if side < 0 else np.pi) + rng.uniform(-0.03, 0.03)
                    probe = ground.polygon_values(_rect(xy, yaw_c, L / 2, W / 2))
                    if probe.size and np.all((probe & 0x7F) == ROAD):
                        prims.append(tpl.placed(xy[None], np.array([yaw_c])))
                        fps.append((xy, yaw_c, L / 2, W / 2, tpl.fv_class[0]))
                s += L / 2 + rng.uniform(*cfg.parked_car_gap_m)
    placed, tries = 0, 0
    while placed < cfg.parked_bikes and tries < 200:
        tries += 1
        road = net.roads[int(rng.integers(len(net.roads)))]
        side = rng.choice([-1.0, 1.0])
        p, n, yaw = side_frame(road, rng.uniform(0.3, 0.7) * road.length_m)
        xy = p + side * n * (road.half_road_m + road.verge_m + 0.35) + np.array([np.cos(yaw), np.sin(yaw)]) * rng.uniform(-4, 4)
        tpl, (L, W) = bike_template(rng)
        probe = ground.polygon_values(_rect(xy, yaw, L / 2, W / 2))
        if probe.size and np.all(np.isin(probe, (SIDEWALK, FORECOURT))):
            prims.append(tpl.placed(xy[None], np.array([yaw])))
            fps.append((xy, yaw, L / 2, W / 2, tpl.fv_class[0]))
            placed += 1
    foot = Footprints(np.array([f[0] for f in fps]).reshape(-1, 2), np.array([f[1] for f in fps]), np.array([f[2] for f in fps]),
                      np.array([f[3] for f in fps]), np.array([f[4] for f in fps], np.uint8))
    return prims, foot
