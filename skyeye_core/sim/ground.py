"""The ground raster: one material id per ``ground_res_m`` cell, lane markings in bit 7.

Materials (low 7 bits) and their FV class: ROAD -> road, SIDEWALK and FORECOURT -> sidewalk,
VERGE, LAWN and GRAVEL -> terrain, FOOTPRINT -> building (only under buildings; used by the
BEV ground truth). Everything but ROAD is raised by the curb height. Cell ``(row, col)`` is
centred on world ``(x0 + col*res, y0 + row*res)`` (OpenCV drawing convention); points outside
the raster read LAWN.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..classes import fv_id
from .config import TownConfig
from .roads import RoadNetwork, normals_left, resample

__all__ = ["ROAD", "SIDEWALK", "FORECOURT", "VERGE", "LAWN", "GRAVEL", "FOOTPRINT", "MARK_BIT", "GroundRaster", "build_ground", "MATERIAL_FV"]

ROAD, SIDEWALK, FORECOURT, VERGE, LAWN, GRAVEL, FOOTPRINT = range(7)
MARK_BIT = 0x80
MATERIAL_MASK = 0x7F

# Ground material -> FV class id (256-entry LUT over the raw raster byte, marking bit ignored).
MATERIAL_FV = np.full(256, 255, dtype=np.uint8)
for _m, _c in ((ROAD, "road"), (SIDEWALK, "sidewalk"), (FORECOURT, "sidewalk"), (VERGE, "terrain"), (LAWN, "terrain"), (GRAVEL, "terrain"), (FOOTPRINT, "building")):
    MATERIAL_FV[_m] = fv_id(_c)
    MATERIAL_FV[_m | MARK_BIT] = fv_id(_c)

_SHIFT = 3  # sub-pixel bits for OpenCV drawing


@dataclass
class GroundRaster:
    data: np.ndarray  # (rows, cols) uint8 material | MARK_BIT
    x0_m: float
    y0_m: float
    res_m: float
    curb_height_m: float

    def cell(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside) of world points (nearest cell)."""
        col = np.floor((x_m - self.x0_m) / self.res_m + 0.5).astype(np.int64)
        row = np.floor((y_m - self.y0_m) / self.res_m + 0.5).astype(np.int64)
        inside = (row >= 0) & (row < self.data.shape[0]) & (col >= 0) & (col < self.data.shape[1])
        return row, col, inside

    def lookup(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Raw raster bytes (material | MARK_BIT) at world points (nearest cell); LAWN outside.

        The raster's outermost ring is lawn (build_ground), so clamping indices to the raster
        reads LAWN for every point outside it with a single gather.
        """
        rows, cols = self.data.shape
        inv = 1.0 / self.res_m
        col = np.clip((np.asarray(x_m) - self.x0_m) * inv + 0.5, 0, cols - 1).astype(np.int64)
        row = np.clip((np.asarray(y_m) - self.y0_m) * inv + 0.5, 0, rows - 1).astype(np.int64)
        return self.data.ravel()[row * cols + col]

    def sample_affine(self, A: np.ndarray, shape_hw: tuple[int, int]) -> np.ndarray:
        """Raster bytes on a grid: output pixel (col j, row i) reads world ``A @ (j, i, 1)`` (A (2, 3)).

        One ``cv2.warpAffine`` (nearest); LAWN outside the raster.
        """
        inv = 1.0 / self.res_m
        M = np.asarray(A, dtype=np.float64) * inv
        M[0, 2] -= self.x0_m * inv
        M[1, 2] -= self.y0_m * inv
        return cv2.warpAffine(self.data, M, (int(shape_hw[1]), int(shape_hw[0])), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=LAWN)

    def to_px(self, xy_m: np.ndarray) -> np.ndarray:
        """World points (N, 2) -> fixed-point OpenCV coordinates (N, 2) int32."""
        return np.round((np.asarray(xy_m) - [self.x0_m, self.y0_m]) / self.res_m * (1 << _SHIFT)).astype(np.int32)

    def draw_polyline(self, pts_m: np.ndarray, width_m: float, value: int, target: np.ndarray | None = None) -> None:
        thick = max(int(round(width_m / self.res_m)), 1)
        cv2.polylines(self.data if target is None else target, [self.to_px(pts_m)], False, int(value), thick, cv2.LINE_8, _SHIFT)

    def fill_band(self, pts_m: np.ndarray, half_width_m: float, value: int) -> None:
        """Fill the band within ``half_width_m`` of a polyline, with flat ends (unlike thick lines)."""
        n = normals_left(pts_m)
        self.fill_polygon(np.concatenate([pts_m + n * half_width_m, (pts_m - n * half_width_m)[::-1]]), value)

    def fill_disc(self, center_m: np.ndarray, radius_m: float, value: int) -> None:
        c = self.to_px(np.asarray(center_m)[None])[0]
        cv2.circle(self.data, (int(c[0]), int(c[1])), int(round(radius_m / self.res_m * (1 << _SHIFT))), int(value), -1, cv2.LINE_8, _SHIFT)

    def fill_polygon(self, poly_m: np.ndarray, value: int, target: np.ndarray | None = None) -> None:
        cv2.fillPoly(self.data if target is None else target, [self.to_px(poly_m)], int(value), cv2.LINE_8, _SHIFT)

    def polygon_values(self, poly_m: np.ndarray) -> np.ndarray:
        """Raster bytes of every cell inside a polygon (N, 2) metres (empty outside the raster)."""
        px = self.to_px(poly_m)
        lo = np.maximum(px.min(0) >> _SHIFT, 0) - 1
        hi = (px.max(0) >> _SHIFT) + 2
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [self.data.shape[1], self.data.shape[0]])
        if np.any(hi <= lo):
            return np.zeros(0, np.uint8)
        roi = np.zeros((hi[1] - lo[1], hi[0] - lo[0]), np.uint8)
        cv2.fillPoly(roi, [px - (lo << _SHIFT)], 1, cv2.LINE_8, _SHIFT)
        return self.data[lo[1]:hi[1], lo[0]:hi[0]][roi > 0]


def _trim(pts: np.ndarray, start_m: float, end_m: float) -> np.ndarray | None:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    keep = (s >= start_m) & (s <= s[-1] - end_m)
    return pts[keep] if keep.sum() >= 2 else None


def _close(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """Morphological closing with a disc (rounds concave corners), via distance transforms.

    Computed at half resolution (corners need no more) and only ever adds cells to ``mask``.
    """
    if radius_px < 1:
        return mask
    small = mask[::2, ::2]
    r = radius_px / 2.0
    d_out = cv2.distanceTransform((~small).astype(np.uint8), cv2.DIST_L2, 3)
    d_in = cv2.distanceTransform((d_out <= r).astype(np.uint8), cv2.DIST_L2, 3)
    closed = np.repeat(np.repeat(d_in > r, 2, axis=0), 2, axis=1)[: mask.shape[0], : mask.shape[1]]
    return mask | closed


def _dashes(pts: np.ndarray, dash_m: float, gap_m: float, phase_m: float) -> list[np.ndarray]:
    p = resample(pts, 0.25)
    s = np.arange(len(p)) * 0.25
    on = ((s + phase_m) % (dash_m + gap_m)) < dash_m
    out = []
    start = None
    for i, v in enumerate(on):
        if v and start is None:
            start = i
        if (not v or i == len(on) - 1) and start is not None:
            if i - start >= 2:
                out.append(p[start:i])
            start = None
    return out


def build_ground(net: RoadNetwork, rng: np.random.Generator, cfg: TownConfig) -> GroundRaster:
    """Rasterise streets, verges, sidewalks, curb fillets, markings and crosswalks."""
    allp = np.concatenate([r.pts for r in net.roads])
    lo = allp.min(0) - cfg.margin_m
    hi = allp.max(0) + cfg.margin_m
    shape = tuple(int(np.ceil(v / cfg.ground_res_m)) + 1 for v in (hi - lo)[::-1])
    g = GroundRaster(np.full(shape, LAWN, np.uint8), float(lo[0]), float(lo[1]), cfg.ground_res_m, cfg.curb_height_m)
    clear = [net.node_clearance_m(i) for i in range(len(net.nodes))]
    degree2 = [i for i in range(len(net.nodes)) if len(net.incident(i)) == 2]
    for r in net.roads:
        g.fill_band(r.pts, r.outer_m, SIDEWALK)
    for i in degree2:  # the outside of a bend
        g.fill_disc(net.nodes[i], min(net.roads[j].outer_m for j, _ in net.incident(i)), SIDEWALK)
    for r in net.roads:
        if r.verge_m > 0:
            seg = _trim(r.pts, clear[r.a] + 2.0, clear[r.b] + 2.0)
            if seg is not None:
                g.fill_band(seg, r.half_road_m + r.verge_m, VERGE)
    for r in net.roads:
        g.fill_band(r.pts, r.half_road_m, ROAD)
    for i in degree2:
        g.fill_disc(net.nodes[i], min(net.roads[j].half_road_m for j, _ in net.incident(i)), ROAD)
    # Round the curbs at intersections: close each layer around every node.
    res = cfg.ground_res_m
    for i, node in enumerate(net.nodes):
        half = clear[i] + cfg.corner_radius_m
        pad = cfg.corner_radius_m + 2.0
        c = (node - [g.x0_m, g.y0_m]) / res
        r0, r1 = int(max(c[1] - (half + pad) / res, 0)), int(min(c[1] + (half + pad) / res, shape[0]))
        c0, c1 = int(max(c[0] - (half + pad) / res, 0)), int(min(c[0] + (half + pad) / res, shape[1]))
        roi = g.data[r0:r1, c0:c1]
        road = _close(roi == ROAD, cfg.corner_radius_m / res)
        paved = _close(roi != LAWN, max(cfg.corner_radius_m - 3.0, 0.0) / res)
        new = roi.copy()
        new[paved & (roi == LAWN)] = SIDEWALK
        new[road] = ROAD
        m = int(pad / res)
        inner = (slice(m if r0 > 0 else 0, None if r1 == shape[0] else -m), slice(m if c0 > 0 else 0, None if c1 == shape[1] else -m))
        roi[inner] = new[inner]
    _markings(g, net, rng, cfg, clear)
    g.data[[0, -1], :] = LAWN
    g.data[:, [0, -1]] = LAWN
    return g


def _markings(g: GroundRaster, net: RoadNetwork, rng: np.random.Generator, cfg: TownConfig, clear: list[float]) -> None:
    marks = np.zeros_like(g.data)
    lw = cfg.lane_width_m
    for r in net.roads:
        seg = _trim(r.pts, clear[r.a] + 4.5, clear[r.b] + 4.5)
        if seg is None:
            continue
        for d in _dashes(seg, 3.0, 6.0, rng.uniform(0, 9)):
            g.draw_polyline(d, 0.12, 255, marks)
        nrm = normals_left(seg)
        for side in (-1.0, 1.0):
            edge = seg + side * nrm * (lw - 0.2 if not r.parking else lw)
            if r.parking:
                for d in _dashes(edge, 1.0, 1.0, 0.0):
                    g.draw_polyline(d, 0.12, 255, marks)
            else:
                g.draw_polyline(edge, 0.12, 255, marks)
        # Stop lines across the right-hand lane and crosswalk stripes at both ends.
        for end in (0, -1):
            p = seg[end]
            d = seg[1] - seg[0] if end == 0 else seg[-1] - seg[-2]
            d = d / np.linalg.norm(d)
            n = np.array([-d[1], d[0]])
            lane_side = 1.0 if end == 0 else -1.0  # entering lane is on the right of the driving direction
            g.draw_polyline(np.array([p, p + lane_side * n * (lw - 0.1)]), 0.35, 255, marks)
            if rng.random() < cfg.crosswalk_prob:
                back = -d if end == 0 else d  # towards the intersection
                c = p + back * 2.0
                for off in np.arange(-r.half_road_m + 0.5, r.half_road_m - 0.3, 1.0):
                    q = c + n * off
                    g.draw_polyline(np.array([q - back * 1.5, q + back * 1.5]), 0.5, 255, marks)
    on_road = cv2.bitwise_and(cv2.compare(g.data, ROAD, cv2.CMP_EQ), marks)  # 255 where a marking lies on the road
    cv2.bitwise_or(g.data, MARK_BIT, dst=g.data, mask=on_road)
