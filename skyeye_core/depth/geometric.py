"""Depth without a network: the ground plane from the camera extrinsics, and stixels for vertical classes.

``geometric_depth`` turns one FV label image into a z-depth map (``--depth geometric``):

* **flat classes** (road, sidewalk, terrain): the pixel ray meets the ground plane ``z_base = h_class`` of the
  vehicle frame (base_link on the road, z up; ``T_base_cam`` from ``/tf_static`` or ``--T-base-cam``). Road is at
  ``h = 0``; sidewalk and terrain stand ``raised_height_m`` (the curb) above it.
* **vertical classes** (building, vegetation, person, two-wheeler, car, truck): the stixel idea. In each image
  column a contiguous run of vertical-class pixels whose lowest pixel touches a flat-class pixel right below it
  (at most ``contact_gap_px`` unlabelled pixels between) stands on the ground there: the contact point ``P`` is
  where the ray through the boundary between the two pixels meets that flat pixel's plane. Every pixel of the
  run gets the depth of the vertical plane through ``P`` facing the camera (normal = the camera's viewing
  direction projected on the ground; for a level camera simply ``z = P_z``). A run that stands on another
  vertical run (a facade above a car), on the image's bottom edge, or on nothing, gets no depth. With
  ``canopy_height_m`` set, vegetation pixels whose point on that plane lies higher than it above the contact get
  none either: a tree crown overhangs its trunk (it is nearer than the trunk's plane by up to its radius), and a
  crown above a farther tree row would get that row's contact. With ``roof_height_m`` set, so do car pixels higher
  than it (the bonnet, roof and glasshouse lie behind the car's vertical face). With ``overhang_m`` set, an object
  pixel (person, two-wheeler, car, truck) whose run ends above the object's true contact, with the ground seen
  below it (a bicycle's frame and the top of its wheels seen side-on, a rider's legs beside the bicycle, a truck's
  cargo box wider than its chassis, a pedestrian's torso wider than the legs: the contact lands far behind the
  object), takes the nearest contact of the same connected object within the class's ``overhang_m`` sideways,
  where that one is more than ``overhang_min_ratio`` times nearer.
* **sky, unknown (255)** and every pixel whose ray does not meet the ground in front of the camera: none (0).

The horizon may lie above the image (the camera looks down: every pixel sees the ground); if it lies below the
image no pixel sees the ground and :class:`InputError` says so. Cost: a dozen vectorised passes over the image
(about 3 ms at 704x192 on one core).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from ..classes import FV_CLASSES, FV_VEGETATION, IGNORE_ID
from ..errors import InputError

__all__ = ["GeometricDepthConfig", "geometric_depth", "run_bottom_rows", "bottom_edge_bound", "ground_rays", "check_extrinsics", "FLAT_FV", "VERTICAL_FV",
           "RAISED_FV"]

FLAT_FV: tuple[int, ...] = tuple(FV_CLASSES.index(n) for n in ("road", "sidewalk", "terrain"))
RAISED_FV: tuple[int, ...] = tuple(FV_CLASSES.index(n) for n in ("sidewalk", "terrain"))
VERTICAL_FV: tuple[int, ...] = tuple(FV_CLASSES.index(n) for n in
                                     ("building", "vegetation", "person", "two_wheeler", "car", "truck"))

_OBJECT_NAMES = ("person", "two_wheeler", "car", "truck")
_NEEDS = ("the camera extrinsics T_base_cam (base_link -> camera optical frame: /tf_static in the bag, or "
          "`skyeye extract --T-base-cam 'x y z roll pitch yaw'`)")


@dataclass(frozen=True)
class GeometricDepthConfig:
    """Parameters of the geometric depth source.

    Attributes:
        raised_height_m: height of sidewalk and terrain above the road (the curb), metres.
        contact_gap_px: unlabelled (255) pixels allowed between a vertical run and the flat pixel below it.
        max_depth_m: contacts (and flat pixels) farther than this get no depth (z-depth, metres).
        canopy_height_m: vegetation stixel pixels higher than this above their contact get no depth (tree crowns
            overhang; hedges, bushes and trunks stay); None = every pixel of the run keeps the contact's depth.
        roof_height_m: car stixel pixels higher than this above their contact get no depth: a car's faces are
            vertical only up to its belt line (bonnet, roof and the glasshouse lie behind the face the stixel
            places; on the tuning town 20 the stixel is within 1 % of depth GT up to 0.9 m and 7-8 % too near above);
            None = every pixel of the run keeps the contact's depth.
        overhang_m: per object class (person, two_wheeler, car, truck), the lateral reach in metres (at the
            neighbour's depth) within which a pixel looks, among the image columns of its own connected object
            (8-connected pixels of its class), for a nearer contact; e.g. ``{two_wheeler: 0.9, person: 0.3}``
            (normalised to sorted (name, reach) pairs); None = off (every run keeps its own contact).
        overhang_min_ratio: a pixel takes that nearer contact only where its own contact is more than this many
            times farther (an overhang seen over the road puts it 1.4-3x too far; an oblique car side's
            neighbouring columns differ by a few per cent and keep their own).
    """

    raised_height_m: float = 0.15
    contact_gap_px: int = 2
    max_depth_m: float = 80.0
    canopy_height_m: float | None = None
    roof_height_m: float | None = None
    overhang_m: Mapping[str, float] | tuple[tuple[str, float], ...] | None = None
    overhang_min_ratio: float = 1.2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.raised_height_m) and 0.0 <= self.raised_height_m < 1.0):
            raise ValueError(f"raised_height_m must be in [0, 1) m, got {self.raised_height_m}")
        if self.contact_gap_px < 0:
            raise ValueError(f"contact_gap_px must be >= 0, got {self.contact_gap_px}")
        if not (math.isfinite(self.max_depth_m) and self.max_depth_m > 0):
            raise ValueError(f"max_depth_m must be > 0, got {self.max_depth_m}")
        if not (math.isfinite(self.overhang_min_ratio) and self.overhang_min_ratio >= 1.0):
            raise ValueError(f"overhang_min_ratio must be >= 1, got {self.overhang_min_ratio}")
        if self.overhang_m is not None:
            pairs = tuple(sorted(dict(self.overhang_m).items()))  # a mapping or (name, reach) pairs
            for name, reach in pairs:
                if name not in _OBJECT_NAMES:
                    raise ValueError(f"overhang_m: class '{name}' is not one of {list(_OBJECT_NAMES)}")
                if not (isinstance(reach, (int, float)) and math.isfinite(reach) and reach > 0):
                    raise ValueError(f"overhang_m: {name}: expected a reach > 0 m, got {reach!r}")
            object.__setattr__(self, "overhang_m", tuple((n, float(r)) for n, r in pairs) or None)
        for key in ("canopy_height_m", "roof_height_m"):
            v = getattr(self, key)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{key} must be > 0 m or None, got {v}")


def check_extrinsics(T_base_cam: np.ndarray | None, what: str = "T_base_cam") -> np.ndarray:
    """(4, 4) float64 ``T_base_cam`` or InputError naming what is needed (absent, not rigid, camera not above ground)."""
    if T_base_cam is None:
        raise InputError(f"--depth geometric needs {_NEEDS}; none given")
    T = np.asarray(T_base_cam, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"{what}: expected a finite (4, 4) transform; --depth geometric needs {_NEEDS}")
    R = T[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-4:
        raise InputError(f"{what}: rotation is not orthonormal; --depth geometric needs {_NEEDS}")
    if not T[2, 3] > 0.05:
        raise InputError(f"{what}: camera height {T[2, 3]:.3f} m above base_link; --depth geometric needs {_NEEDS} "
                         "with base_link on the ground and the camera above it")
    return T


@lru_cache(maxsize=8)
def _rays(K_bytes: bytes, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    Kinv = np.linalg.inv(np.frombuffer(K_bytes, dtype=np.float64).reshape(3, 3))
    u = np.arange(w, dtype=np.float64)
    v_edge = np.arange(h + 1, dtype=np.float64) - 0.5  # row r's upper edge is v = r - 0.5
    centre = (np.stack(np.meshgrid(u, np.arange(h, dtype=np.float64), indexing="xy"), -1) @ Kinv[:2, :2].T) + Kinv[:2, 2]
    edges = (np.stack(np.meshgrid(u, v_edge, indexing="xy"), -1) @ Kinv[:2, :2].T) + Kinv[:2, 2]
    centre.setflags(write=False)
    edges.setflags(write=False)
    return centre, edges  # (H, W, 2) and (H + 1, W, 2): x, y of the ray with z = 1


def ground_rays(K: np.ndarray, image_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Rays ``K^-1 [u, v, 1]`` (z = 1) of pixel centres ``(H, W, 2)`` and of row boundaries ``(H + 1, W, 2)``
    (``[r]`` is the upper edge of row r, ``v = r - 0.5``): x and y components."""
    K = np.ascontiguousarray(K, dtype=np.float64)
    return _rays(K.tobytes(), int(image_hw[0]), int(image_hw[1]))


def _base_z_rate(rays_xy: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Base-z change per metre of camera z along rays (..., 2) (z = 1): < 0 looks down."""
    return rays_xy[..., 0] * R[2, 0] + rays_xy[..., 1] * R[2, 1] + R[2, 2]


def _plane_depth(rays_xy: np.ndarray, R: np.ndarray, cam_h: float, plane_h: np.ndarray | float) -> np.ndarray:
    """z-depth where rays (..., 2) (z = 1) meet ``z_base = plane_h``; 0 where they do not (in front)."""
    down = _base_z_rate(rays_xy, R)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (np.asarray(plane_h) - cam_h) / down
    return np.where((down < -1e-9) & np.isfinite(d) & (d > 0), d, 0.0)


@dataclass(frozen=True)
class _Tables:
    """Per-(K, extrinsics, config) lookup tables, float32. ``flat[k]``: depth of pixel centres on plane k (road,
    raised); ``edge[k]`` (H + 1, W): depth of row upper edges on plane k, pre-multiplied by ``n . edge ray``;
    ``inv_nr`` (H, W): ``1 / (n . centre ray)`` (n = horizontal viewing direction); ``up`` (H, W): base-z change
    per metre of z-depth along the centre ray; ``cam_h``: camera height above the road, metres."""

    flat: np.ndarray
    edge: np.ndarray
    inv_nr: np.ndarray
    sees_ground: bool
    up: np.ndarray
    cam_h: float


@lru_cache(maxsize=8)
def _tables(K_bytes: bytes, T_bytes: bytes, h: int, w: int, raised_m: float, max_m: float) -> _Tables:
    K = np.frombuffer(K_bytes, dtype=np.float64).reshape(3, 3)
    T = np.frombuffer(T_bytes, dtype=np.float64).reshape(4, 4)
    R, cam_h = T[:3, :3], float(T[2, 3])
    centre, edges = ground_rays(K, (h, w))
    sees = bool((_base_z_rate(edges[h], R) < -1e-9).any())
    flat = np.stack([_plane_depth(centre, R, cam_h, 0.0), _plane_depth(centre, R, cam_h, raised_m)])
    edge = np.stack([_plane_depth(edges, R, cam_h, 0.0), _plane_depth(edges, R, cam_h, raised_m)])
    flat[flat > max_m] = 0.0
    edge[edge > max_m] = 0.0
    fwd = R[:, 2] - R[2, 2] * np.array([0.0, 0.0, 1.0])  # viewing direction in base, projected on the ground
    nrm = np.linalg.norm(fwd)
    n = (R.T @ (fwd / nrm)) if nrm > 1e-9 else np.array([0.0, 0.0, 1.0])
    edge = edge * (edges[..., 0] * n[0] + edges[..., 1] * n[1] + n[2])[None]
    with np.errstate(divide="ignore"):
        nr = centre[..., 0] * n[0] + centre[..., 1] * n[1] + n[2]
        inv_nr = np.where(nr > 1e-9, 1.0 / np.where(nr > 1e-9, nr, 1.0), 0.0)
    up = _base_z_rate(centre, R)
    out = _Tables(flat.astype(np.float32), edge.astype(np.float32), inv_nr.astype(np.float32), sees,
                  up.astype(np.float32), cam_h)
    for a in (out.flat, out.edge, out.inv_nr, out.up):
        a.setflags(write=False)
    return out


_CAR = FV_CLASSES.index("car")
_LUT_FLAT = np.zeros(256, bool)
_LUT_FLAT[list(FLAT_FV)] = True
_LUT_VERT = np.zeros(256, bool)
_LUT_VERT[list(VERTICAL_FV)] = True
_LUT_RAISED = np.zeros(256, np.intp)
_LUT_RAISED[list(RAISED_FV)] = 1


def _rev_cummin(a: np.ndarray) -> np.ndarray:
    """``out[r] = min(a[r:])`` along axis 0."""
    return np.minimum.accumulate(a[::-1], axis=0)[::-1]


def run_bottom_rows(fv_labels: np.ndarray) -> np.ndarray:
    """(H, W) int32: for every pixel, the row of the lowest pixel of its run (the contiguous pixels of its class in
    its column; a class change or the image's bottom ends a run)."""
    lab = np.asarray(fv_labels)
    h, w = lab.shape
    last = np.ones((h, w), bool)
    np.not_equal(lab[1:], lab[:-1], out=last[:-1])
    rows = np.arange(h, dtype=np.int32)[:, None]
    return _rev_cummin(np.where(last, rows, h).astype(np.int32))


def geometric_depth(fv_labels: np.ndarray, K: np.ndarray, T_base_cam: np.ndarray,
                    cfg: GeometricDepthConfig = GeometricDepthConfig()) -> np.ndarray:
    """z-depth (H, W) float32 metres of one labelled frame from the ground plane alone, 0 = none.

    Args:
        fv_labels: (H, W) uint8 FV ids (255 = unlabelled), the image size of ``K``.
        K: (3, 3) intrinsics.
        T_base_cam: (4, 4) camera optical frame -> base_link (base_link on the road, z up).
        cfg: curb height, contact gap, range.
    Raises:
        InputError: extrinsics absent or implausible, or a pitch that puts the horizon below the image.
    """
    lab = np.asarray(fv_labels)
    if lab.ndim != 2:
        raise ValueError(f"geometric_depth: fv_labels must be (H, W), got {lab.shape}")
    T = check_extrinsics(T_base_cam)
    h, w = lab.shape
    tb = _tables(np.ascontiguousarray(K, dtype=np.float64).tobytes(), np.ascontiguousarray(T).tobytes(), h, w,
                 float(cfg.raised_height_m), float(cfg.max_depth_m))
    if not tb.sees_ground:
        R = T[:3, :3]
        pitch = math.degrees(math.asin(max(-1.0, min(1.0, -R[2, 2]))))
        raise InputError(f"T_base_cam: the camera looks {pitch:.1f} deg down, which puts the horizon below the "
                         f"image ({w}x{h}): no pixel sees the ground, so --depth geometric cannot work; check the "
                         "extrinsics (/tf_static or --T-base-cam)")
    lab8 = lab.astype(np.uint8, copy=False)
    flat, vert = _LUT_FLAT[lab8], _LUT_VERT[lab8]
    raised = _LUT_RAISED[lab8]
    rows = np.arange(h, dtype=np.int32)[:, None]
    d_flat = np.where(raised == 1, tb.flat[1], tb.flat[0])
    out = np.where(flat, d_flat, np.float32(0.0))
    if not vert.any():
        return out
    run_end = run_bottom_rows(lab8) + 1  # first row below each pixel's run of one class
    # first labelled row at or below each row (unlabelled gaps are skipped); row h = beyond the image
    nxt = np.full((h + 1, w), h, np.int32)
    nxt[:h] = _rev_cummin(np.where(lab8 != IGNORE_ID, rows, h).astype(np.int32))
    col = np.arange(w, dtype=np.int32)[None, :]
    stop = nxt.ravel().take(np.minimum(run_end, h) * w + col)  # (H, W) the row a run stands on
    idx = np.minimum(stop, h - 1) * w + col  # flat index of that pixel (row stride w in every table)
    ok = vert & (stop < h) & (stop - run_end <= cfg.contact_gap_px)
    ok &= flat.ravel().take(idx)
    which = raised.ravel().take(idx)  # plane of the flat pixel the run stands on
    edge_d = np.where(which == 1, tb.edge[1].ravel().take(idx), tb.edge[0].ravel().take(idx))
    t = edge_d * tb.inv_nr
    ok &= t > 0
    if cfg.canopy_height_m is not None or cfg.roof_height_m is not None:
        # height of the pixel's point above the plane its run stands on
        above = tb.cam_h + t * tb.up - np.where(which == 1, np.float32(cfg.raised_height_m), np.float32(0.0))
        for cls, cap in ((FV_VEGETATION, cfg.canopy_height_m), (_CAR, cfg.roof_height_m)):
            if cap is not None:
                ok &= ~((lab8 == cls) & (above > cap))
    if cfg.overhang_m is not None:
        t = np.where(ok, t, np.float32(0.0))
        for name, reach_m in cfg.overhang_m:
            t = _overhang(t, lab8 == FV_CLASSES.index(name), float(K[0, 0]), reach_m, cfg.overhang_min_ratio)
    out[ok] = t[ok]
    out[out > cfg.max_depth_m] = 0.0
    return out


def _overhang(t: np.ndarray, mask: np.ndarray, fx: float, reach_m: float, min_ratio: float) -> np.ndarray:
    """Contacts (H, W) ``t`` (0 = none) of the class ``mask`` (H, W) bool with overhangs replaced.

    Per 8-connected object of ``mask``: ``near[c]`` is the nearest contact among its pixels in column c; a pixel in
    column c whose own contact exceeds ``min_ratio`` times the nearest ``near[c']`` with ``|c - c'| * near[c'] / fx
    <= reach_m`` (the columns' lateral offset at that depth) takes it. Pixels outside ``mask`` or without a contact
    are returned unchanged.
    """
    has = mask & (t > 0)
    if not has.any():
        return t
    _, comp, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    out = t.copy()
    reach_px = reach_m * fx
    for k in np.unique(comp[has]):
        x0, y0, w, h = (int(v) for v in stats[k, :4])
        sub = comp[y0:y0 + h, x0:x0 + w] == k
        own = np.where(sub & (t[y0:y0 + h, x0:x0 + w] > 0), t[y0:y0 + h, x0:x0 + w], np.float32(np.inf))
        near = own.min(axis=0)  # (w,) nearest contact per column of this object
        best = near.copy()
        s_max = min(w - 1, int(math.ceil(reach_px / float(near[np.isfinite(near)].min()))))
        for s in range(1, s_max + 1):
            np.minimum(best[:-s], np.where(near[s:] * s <= reach_px, near[s:], np.inf), out=best[:-s])
            np.minimum(best[s:], np.where(near[:-s] * s <= reach_px, near[:-s], np.inf), out=best[s:])
        swap = np.isfinite(own) & (own > min_ratio * best[None, :])
        if swap.any():
            view = out[y0:y0 + h, x0:x0 + w]
            view[swap] = np.broadcast_to(best[None, :], own.shape)[swap]
    return out


def bottom_edge_bound(fv_labels: np.ndarray, K: np.ndarray, T_base_cam: np.ndarray,
                      classes: tuple[int, ...] = VERTICAL_FV, cfg: GeometricDepthConfig = GeometricDepthConfig()) -> np.ndarray:
    """Upper bound (H, W) float32 on the z-depth of objects cut by the image's bottom edge, 0 = none.

    In each column whose bottom-row pixel is of one of ``classes``, the run of that class from the bottom row
    upwards (a class change or an unlabelled pixel ends it) has no visible ground contact: it stands on the
    ground below the image, so nearer than the road-plane point seen at the image's bottom edge (``v = H - 0.5``).
    Every pixel of the run gets the depth of the vertical plane facing the camera through that point, the same
    tables as the stixels of :func:`geometric_depth` (for a level camera simply the ground point's z). Columns
    whose bottom edge does not see the road within ``cfg.max_depth_m`` get none.

    Args:
        fv_labels: (H, W) uint8 FV ids (255 = unlabelled), the image size of ``K``.
        K: (3, 3) intrinsics; T_base_cam: (4, 4) camera optical frame -> base_link.
        classes: FV ids whose bottom-edge runs are bounded.
    """
    lab = np.asarray(fv_labels).astype(np.uint8, copy=False)
    if lab.ndim != 2:
        raise ValueError(f"bottom_edge_bound: fv_labels must be (H, W), got {lab.shape}")
    T = check_extrinsics(T_base_cam)
    h, w = lab.shape
    tb = _tables(np.ascontiguousarray(K, dtype=np.float64).tobytes(), np.ascontiguousarray(T).tobytes(), h, w,
                 float(cfg.raised_height_m), float(cfg.max_depth_m))
    lut = np.zeros(256, bool)
    lut[list(classes)] = True
    bottom = lab[-1]
    run = np.logical_and.accumulate((lab == bottom[None, :])[::-1], axis=0)[::-1] & lut[bottom][None, :]
    bound = tb.edge[0][h][None, :] * tb.inv_nr  # horizontal distance of the bottom-edge road point -> z-depth
    return np.where(run & (bound > 0), bound, np.float32(0.0)).astype(np.float32)
