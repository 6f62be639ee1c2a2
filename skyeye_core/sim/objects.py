"""Primitives (boxes, vertical cylinders, ellipsoids) and the object templates built from them.

Every primitive stands upright and is rotated only about the world z axis (``yaw``), so the
ray caster intersects it in its own frame with a 2-D rotation. Object templates live in an
object frame (x forward, y left, z up, origin on the ground at the footprint centre) and are
placed with :meth:`Prims.placed`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..classes import IGNORE_ID, fv_id

__all__ = [
    "BOX", "CYLINDER", "ELLIPSOID", "Prims", "Footprints", "Material",
    "prims_from_rows", "car_template", "truck_template", "person_template", "cyclist_template", "bike_template",
]

BOX, CYLINDER, ELLIPSOID = 0, 1, 2


class Material:
    """Shading recipes (see shading.py)."""

    FACADE, PAINT, CABIN, TRUCK_CAB, CARGO, CHASSIS, CLOTH, SKIN, BIKE, TRUNK, FOLIAGE, HEDGE, POLE = range(13)


@dataclass
class Prims:
    """Struct of arrays, N primitives.

    kind (N,) int8; center (N, 3) m (world or object frame); yaw (N,) rad; half (N, 3) m
    (box half extents; cylinder (r, r, half height); ellipsoid radii); material (N,) int16;
    fv_class (N,) uint8; colour (N, 3) float32 albedo in [0, 1]; param (N, 2) float32 texture
    parameters (facade: window spacing, floor height; vehicles: length); obj (N,) int32 owning
    object id.
    """

    kind: np.ndarray
    center: np.ndarray
    yaw: np.ndarray
    half: np.ndarray
    material: np.ndarray
    fv_class: np.ndarray
    colour: np.ndarray
    param: np.ndarray
    obj: np.ndarray

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    @staticmethod
    def empty() -> Prims:
        return Prims(np.zeros(0, np.int8), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0, np.int16),
                     np.zeros(0, np.uint8), np.zeros((0, 3), np.float32), np.zeros((0, 2), np.float32), np.zeros(0, np.int32))

    @staticmethod
    def concat(parts: list[Prims]) -> Prims:
        parts = [p for p in parts if len(p)]
        if not parts:
            return Prims.empty()
        return Prims(*[np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Prims)])

    def take(self, idx: np.ndarray) -> Prims:
        return Prims(*[getattr(self, f.name)[idx] for f in fields(Prims)])

    def placed(self, xy: np.ndarray, yaw: np.ndarray) -> Prims:
        """Copies of this template at poses ``xy`` (M, 2), ``yaw`` (M,): M*N primitives.

        ``obj`` becomes the pose index (callers offset it to global object ids).
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        yaw = np.asarray(yaw, dtype=np.float64).reshape(-1)
        m, n = len(yaw), len(self)
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        lx, ly = self.center[None, :, 0], self.center[None, :, 1]
        center = np.empty((m, n, 3))
        center[..., 0] = xy[:, :1] + c * lx - s * ly
        center[..., 1] = xy[:, 1:] + s * lx + c * ly
        center[..., 2] = self.center[None, :, 2]
        rep = lambda a: np.broadcast_to(a[None], (m,) + a.shape).reshape((m * n,) + a.shape[1:]).copy()  # noqa: E731
        return Prims(rep(self.kind), center.reshape(-1, 3), (yaw[:, None] + self.yaw[None]).reshape(-1), rep(self.half),
                     rep(self.material), rep(self.fv_class), rep(self.colour), rep(self.param),
                     (np.arange(m, dtype=np.int32)[:, None] + 0 * self.obj[None]).reshape(-1))

    def bound_radius(self) -> np.ndarray:
        """Radius (N,) of a sphere around each primitive centre that contains it."""
        return np.linalg.norm(self.half, axis=1)


@dataclass
class Footprints:
    """Ground footprints of objects for the BEV ground truth: rotated rectangles.

    center (M, 2) m; yaw (M,) rad; half_len (M,), half_wid (M,) m; bev_fv_class (M,) uint8 FV
    class (mapped to BEV by the caller).
    """

    center: np.ndarray
    yaw: np.ndarray
    half_len: np.ndarray
    half_wid: np.ndarray
    fv_class: np.ndarray

    @staticmethod
    def concat(parts: list[Footprints]) -> Footprints:
        parts = [p for p in parts if len(p.yaw)]
        if not parts:
            return Footprints(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.uint8))
        return Footprints(*[np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Footprints)])


def prims_from_rows(rows: list[tuple]) -> Prims:
    """Template from rows (kind, center(3), half(3), material, class name|None, colour(3), param|(p0, p1))."""
    return Prims(
        np.array([r[0] for r in rows], np.int8),
        np.array([r[1] for r in rows], np.float64),
        np.zeros(len(rows)),
        np.array([r[2] for r in rows], np.float64),
        np.array([r[3] for r in rows], np.int16),
        np.array([IGNORE_ID if r[4] is None else fv_id(r[4]) for r in rows], np.uint8),
        np.array([r[5] for r in rows], np.float32),
        np.array([np.broadcast_to(np.asarray(r[6], np.float32), (2,)) for r in rows], np.float32),
        np.zeros(len(rows), np.int32),
    )


_PAINTS = np.array([
    (0.85, 0.85, 0.86), (0.13, 0.13, 0.14), (0.45, 0.46, 0.48), (0.65, 0.66, 0.68), (0.55, 0.07, 0.06),
    (0.10, 0.18, 0.42), (0.20, 0.30, 0.22), (0.80, 0.70, 0.50), (0.30, 0.20, 0.14), (0.88, 0.88, 0.82),
], np.float32)


def car_template(rng: np.random.Generator) -> tuple[Prims, tuple[float, float]]:
    """A car (about 4.5 x 1.8 x 1.5 m): body and glasshouse. Returns (prims, (length, width))."""
    L, W, H = rng.uniform(4.1, 4.9), rng.uniform(1.72, 1.9), rng.uniform(1.42, 1.6)
    belt = 0.58 * H
    paint = _PAINTS[rng.integers(len(_PAINTS))] * rng.uniform(0.9, 1.05)
    cab_len = L * rng.uniform(0.5, 0.6)
    rows = [
        (BOX, (0.0, 0.0, belt / 2), (L / 2, W / 2, belt / 2), Material.PAINT, "car", paint, L),
        (BOX, (-0.06 * L, 0.0, belt + (H - belt) / 2), (cab_len / 2, W / 2 - 0.1, (H - belt) / 2), Material.CABIN, "car", paint, cab_len),
    ]
    return prims_from_rows(rows), (L, W)


def truck_template(rng: np.random.Generator) -> tuple[Prims, tuple[float, float]]:
    """A box truck 8-12 m long: cab, chassis and cargo box."""
    L, W, H = rng.uniform(8.0, 12.0), 2.5, rng.uniform(3.3, 3.9)
    cab = np.array([(0.9, 0.9, 0.92), (0.75, 0.1, 0.08), (0.1, 0.25, 0.6), (0.95, 0.8, 0.2)][rng.integers(4)], np.float32)
    cargo = np.array([(0.92, 0.92, 0.9), (0.7, 0.72, 0.75), (0.3, 0.45, 0.35)][rng.integers(3)], np.float32)
    cab_len = 2.3
    rows = [
        (BOX, (L / 2 - cab_len / 2, 0.0, 1.45), (cab_len / 2, W / 2 - 0.05, 1.45), Material.TRUCK_CAB, "truck", cab, 2.9),
        (BOX, (-cab_len / 2 + 0.05, 0.0, 0.55), ((L - cab_len) / 2 - 0.05, W / 2 - 0.15, 0.55), Material.CHASSIS, "truck", (0.12, 0.12, 0.13), L),
        (BOX, (-cab_len / 2 - 0.05, 0.0, 1.1 + (H - 1.1) / 2), ((L - cab_len) / 2 - 0.15, W / 2, (H - 1.1) / 2), Material.CARGO, "truck", cargo, L),
    ]
    return prims_from_rows(rows), (L, W)


def _cloth(rng: np.random.Generator) -> np.ndarray:
    base = rng.uniform(0.08, 0.75, 3) if rng.random() < 0.5 else np.full(3, rng.uniform(0.08, 0.6))
    return base.astype(np.float32)


def person_template(rng: np.random.Generator, cls: str = "person") -> tuple[Prims, tuple[float, float]]:
    """A pedestrian (about 0.5 x 0.5 x 1.75 m): legs, torso, head."""
    h = rng.uniform(1.6, 1.9)
    skin = np.array([(0.85, 0.68, 0.55), (0.6, 0.42, 0.3), (0.4, 0.27, 0.18)][rng.integers(3)], np.float32)
    rows = [
        (BOX, (0.0, 0.0, 0.24 * h), (0.14, 0.17, 0.24 * h), Material.CLOTH, cls, _cloth(rng), 0.0),
        (BOX, (0.0, 0.0, 0.48 * h + 0.17 * h), (0.16, 0.25, 0.17 * h), Material.CLOTH, cls, _cloth(rng), 0.0),
        (ELLIPSOID, (0.0, 0.0, 0.82 * h + 0.09 * h), (0.1, 0.09, 0.09 * h), Material.SKIN, cls, skin, 0.0),
    ]
    return prims_from_rows(rows), (0.5, 0.5)


def bike_template(rng: np.random.Generator) -> tuple[Prims, tuple[float, float]]:
    """A bicycle (1.75 x 0.6 m footprint incl. handlebar) as one thin box with a wheel pattern."""
    colour = np.array([(0.1, 0.1, 0.1), (0.6, 0.1, 0.1), (0.1, 0.3, 0.6), (0.8, 0.8, 0.8)][rng.integers(4)], np.float32)
    rows = [(BOX, (0.0, 0.0, 0.5), (0.875, 0.07, 0.5), Material.BIKE, "two_wheeler", colour, 0.0),
            (BOX, (0.55, 0.0, 1.0), (0.04, 0.3, 0.03), Material.POLE, "two_wheeler", (0.15, 0.15, 0.15), 0.0)]
    return prims_from_rows(rows), (1.75, 0.6)


def cyclist_template(rng: np.random.Generator) -> tuple[Prims, tuple[float, float]]:
    """Bicycle plus rider (the rider is two_wheeler too, KITTI-360 merged classes)."""
    bike, fp = bike_template(rng)
    h = rng.uniform(1.65, 1.85)
    rows = [
        (BOX, (-0.1, 0.0, 0.72), (0.22, 0.16, 0.22), Material.CLOTH, "two_wheeler", _cloth(rng), 0.0),
        (BOX, (-0.05, 0.0, 1.2), (0.17, 0.22, 0.3), Material.CLOTH, "two_wheeler", _cloth(rng), 0.0),
        (ELLIPSOID, (0.05, 0.0, 1.5 + 0.09 * h), (0.11, 0.1, 0.13), Material.SKIN, "two_wheeler", (0.8, 0.65, 0.5), 0.0),
    ]
    return Prims.concat([bike, prims_from_rows(rows)]), fp
