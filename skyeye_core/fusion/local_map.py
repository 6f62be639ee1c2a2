"""``LocalMap``: per-class evidence of a rolling BEV map in the odom frame (numpy only).

The fusion rule (docs/fusion.md). Each map cell holds one evidence value per class, ``e_c >= 0``.
When a frame observes the cell with class ``k`` and confidence ``p`` (``p >= min_confidence``,
class not 255), then, for every class, ``e_c <- d_c * e_c`` and ``e_k <- e_k + p``, with ``d_c``
= ``decay_static`` for road/sidewalk/building/terrain and ``decay_dynamic`` for
person/two-wheeler/car/truck (:data:`skyeye_core.classes.BEV_STATIC` / ``BEV_DYNAMIC``). The
evidence is a confidence-weighted vote with exponential forgetting per observation: a car that
has left a cell fades after a few observations of the road there, a static class needs many
contrary observations. A cell outside the frame's field of view (or unknown in the frame) is
not touched: it keeps its evidence. The fused class is ``argmax_c e_c``, the fused confidence
``max_c e_c / sum_c e_c``; a cell never observed since it entered the window is unknown (255).

Memory is fixed by the map size (``n*n*(8*C + 34)`` bytes with the preallocated work arrays: 28.4 MB at the lite
grid for 80 m): the window re-centres by whole cells on a ring buffer, clearing only the cells that enter.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..classes import BEV_CLASSES, BEV_DYNAMIC, IGNORE_ID
from ..errors import InputError
from ..geometry import GridSpec, make_T
from .config import FusionConfig
from .window import RollingWindow, ground_affine

__all__ = ["LocalMap", "MapView", "decay_table"]

_RENORM_BELOW = 1e-20  # a decay scale below this is folded into the evidence (float32 stays finite)


def decay_table(config: FusionConfig, class_names: tuple[str, ...] = BEV_CLASSES) -> np.ndarray:
    """Per-class retention ``d_c`` (C,) float32: dynamic classes (by name) get ``decay_dynamic``."""
    dynamic = {BEV_CLASSES[i] for i in BEV_DYNAMIC}
    return np.array([config.decay_dynamic if n in dynamic else config.decay_static for n in class_names], np.float32)


class MapView:
    """The published state of a :class:`LocalMap` (arrays in the OccupancyGrid layout: rows = odom +y,
    columns = odom +x, cell (0, 0) at ``origin_xy_m``).

    Attributes:
        classes: (n, n) uint8 fused class ids, 255 = unknown (never observed).
        confidence: (n, n) float32 fused confidence in [0, 1] (0 where unknown).
        origin_xy_m: odom (x, y) of the lower-left corner of cell (0, 0).
        ground_z_m: odom z of the ground under the camera at the last update (the map plane's height).
        cell_m: cell edge, metres.
    """

    def __init__(self, classes: np.ndarray, confidence: np.ndarray, origin_xy_m: tuple[float, float],
                 ground_z_m: float, cell_m: float) -> None:
        self.classes, self.confidence = classes, confidence
        self.origin_xy_m, self.ground_z_m, self.cell_m = origin_xy_m, float(ground_z_m), float(cell_m)

    @property
    def observed(self) -> np.ndarray:
        """(n, n) bool: cells observed at least once."""
        return self.classes != IGNORE_ID

    @property
    def observed_area_m2(self) -> float:
        return float(np.count_nonzero(self.observed)) * self.cell_m ** 2

    @property
    def T_odom_map(self) -> np.ndarray:
        """(4, 4) pose of the map's cell (0, 0) corner in odom (axes = odom axes)."""
        return make_T(np.eye(3), [self.origin_xy_m[0], self.origin_xy_m[1], self.ground_z_m])


class LocalMap:
    """A rolling local BEV map in the odom frame.

    Args:
        grid: the model's GridSpec (sets the cell size and the frame shape).
        config: :class:`FusionConfig`.
        class_names: the model's class names (decay by name; default the 8 BEV classes).
    """

    def __init__(self, grid: GridSpec, config: FusionConfig | None = None,
                 class_names: tuple[str, ...] = BEV_CLASSES) -> None:
        self.grid = grid
        self.config = config or FusionConfig()
        self.class_names = tuple(class_names)
        self.num_classes = len(self.class_names)
        if not 1 <= self.num_classes < IGNORE_ID:
            raise InputError(f"LocalMap: {self.num_classes} classes; expected 1..254")
        self.window = RollingWindow(grid.bev_cell_m, self.config.size_m)
        n = self.window.n
        self.decay = decay_table(self.config, self.class_names)  # (C,) per-class retention, for reference
        # Evidence e_c = S[c] * G[group(c)]: one scale per decay group (static, dynamic) per cell, so an
        # observation multiplies 2 scales instead of C evidences and adds to one S entry only.
        dyn = {BEV_CLASSES[i] for i in BEV_DYNAMIC}
        self._group = np.array([1 if name in dyn else 0 for name in self.class_names], np.intp)  # (C,)
        self._group_decay = np.array([[self.config.decay_static], [self.config.decay_dynamic]], np.float32)
        self._scaled = np.zeros((self.num_classes, n * n), np.float32)  # S (C, n*n)
        self._scale = np.ones((2, n * n), np.float32)  # G (2, n*n)
        self._id_lut = np.full(256, IGNORE_ID, np.uint8)  # ids the model does not list -> no observation
        self._id_lut[: self.num_classes] = np.arange(self.num_classes)
        self._dyn_lut = np.zeros(256, np.uint8)  # class id -> 1 for the dynamic group
        self._dyn_lut[: self.num_classes] = self._group
        self._id_mask = np.int32((1 << max(1, (self.num_classes - 1).bit_length())) - 1)
        self._class_ids = np.arange(self.num_classes, dtype=np.int32)[:, None]
        self._work_g = np.empty(2 * n * n, np.float32)
        self._work_e = np.empty(self.num_classes * n * n, np.float32)
        self._work_i = np.empty(n * n, np.intp)
        self._classes = np.full(n * n, IGNORE_ID, np.uint8)
        self._confidence = np.zeros(n * n, np.float32)
        self._out_classes = np.empty((n, n), np.uint8)
        self._out_confidence = np.empty((n, n), np.float32)
        self.ground_z_m = 0.0
        self.frames = 0
        self.started = False

    # ---- state ---------------------------------------------------------------------
    @property
    def nbytes(self) -> int:
        """Bytes held by the map's arrays (fixed by the size, never by the drive's length)."""
        return sum(a.nbytes for a in (self._scaled, self._scale, self._classes, self._confidence, self._out_classes,
                                      self._out_confidence, self._work_g, self._work_e, self._work_i))

    def reset(self) -> None:
        """Forget everything (after an odometry jump); the next update places the window again."""
        self._scaled.fill(0.0)
        self._scale.fill(1.0)
        self._classes.fill(IGNORE_ID)
        self._confidence.fill(0.0)
        self.frames = 0
        self.started = False

    def recentre(self, centre_xy_m: tuple[float, float] | np.ndarray) -> None:
        """Move the window by whole cells so that ``centre_xy_m`` (odom) is in its central cell."""
        ox, oy = self.window.origin_for(centre_xy_m)
        if not self.started:
            self.window.ox, self.window.oy = ox, oy
            self.started = True
            return
        rows, cols = self.window.move_to(ox, oy)
        n = self.window.n
        sc = self._scaled.reshape(-1, n, n)
        g = self._scale.reshape(2, n, n)
        cl = self._classes.reshape(n, n)
        cf = self._confidence.reshape(n, n)
        for r in rows:
            sc[:, r], g[:, r], cl[r], cf[r] = 0.0, 1.0, IGNORE_ID, 0.0
        for c in cols:
            sc[:, :, c], g[:, :, c], cl[:, c], cf[:, c] = 0.0, 1.0, IGNORE_ID, 0.0

    # ---- fusion ----------------------------------------------------------------------
    def update(self, classes_zx: np.ndarray, confidence_zx: np.ndarray | None, T_odom_grid: np.ndarray,
               ground_y_m: float, recentre: bool = True) -> int:
        """Fuse one frame.

        Args:
            classes_zx: (Z, X) uint8 class ids in the tensor view, 255 = no observation.
            confidence_zx: (Z, X) float32 confidence (the weight of each observation); None = 1 everywhere.
            T_odom_grid: (4, 4) pose of the frame's grid frame in odom at the frame's stamp.
            ground_y_m: grid-frame y of the ground (the camera height above it).
            recentre: first re-centre the window on the point ``centre_ahead_m`` ahead of the camera.
        Returns:
            The number of map cells updated.
        Raises:
            InputError: wrong shapes, or a pose that is not rigid / looks at the ground edge-on.
        """
        cls = np.asarray(classes_zx)
        if cls.shape != self.grid.bev_shape_zx or cls.dtype != np.uint8:
            raise InputError(f"bev_classes: expected uint8 {self.grid.bev_shape_zx}, got {cls.dtype} {cls.shape}")
        if confidence_zx is None:
            conf = np.ones(cls.shape, np.float32)
        else:
            conf = np.asarray(confidence_zx, dtype=np.float32)
            if conf.shape != cls.shape:
                raise InputError(f"bev_confidence: expected {cls.shape}, got {conf.shape}")
        # An observation: a known class id with a confidence > 0 (and >= min_confidence); NaN never is one.
        # (OpenCV LUT / compare: ~10x faster than the numpy equivalents on a lite frame.)
        cls, conf = np.ascontiguousarray(cls), np.ascontiguousarray(conf)
        minc = self.config.min_confidence
        ok = cv2.compare(conf, float(minc), cv2.CMP_GE) if minc > 0 else cv2.compare(conf, 0.0, cv2.CMP_GT)
        cls = cv2.bitwise_or(cv2.LUT(cls, self._id_lut), cv2.bitwise_not(ok))
        T = np.asarray(T_odom_grid, dtype=np.float64)
        ground_affine(T, ground_y_m)  # validates the pose before anything changes
        if recentre or not self.started:
            self.recentre(self.window.centre_point(T, self.config.centre_ahead_m))
        self.ground_z_m = float(T[2, 1] * ground_y_m + T[2, 3])
        s = self.window.sample_frame(self.grid, np.ascontiguousarray(cls), np.ascontiguousarray(conf), T, ground_y_m)
        self.frames += 1
        if s.idx.size:
            self._fuse(s.idx, s.k, s.w)
        return int(s.idx.size)

    def _fuse(self, idx: np.ndarray, k: np.ndarray, w: np.ndarray) -> None:
        """Apply one observation (class ``k``, weight ``w``) to each storage cell ``idx`` (distinct cells).

        Work arrays are preallocated (``_work_*``): fresh multi-MB temporaries cost page faults every frame.
        """
        nn, C, N = self._classes.size, self.num_classes, idx.size
        idx = idx.astype(np.intp, copy=False)
        g = self._work_g[: 2 * N].reshape(2, N)
        np.take(self._scale, idx, axis=1, out=g, mode="clip")
        g *= self._group_decay
        low = np.flatnonzero(np.minimum(g[0], g[1]) < _RENORM_BELOW)
        if low.size:  # fold the scale into S for those cells (rare: after ~90 observations at decay 0.6)
            cells = idx[low]
            for j in (0, 1):
                members = np.flatnonzero(self._group == j)
                if members.size:
                    self._scaled[np.ix_(members, cells)] *= g[j, low]
            g[:, low] = 1.0
        for j in (0, 1):
            self._scale[j][idx] = g[j]
        flat = self._work_i[:N]
        np.multiply(k, nn, out=flat, dtype=np.intp)
        flat += idx
        sf = self._scaled.reshape(-1)
        dyn = cv2.LUT(k, self._dyn_lut).reshape(-1).view(bool)
        inc = np.where(dyn, g[1], g[0])  # the scale of each observed class's group
        np.divide(w, inc, out=inc)
        sf[flat] += inc
        e = self._work_e[: C * N].reshape(C, N)
        np.take(self._scaled, idx, axis=1, out=e, mode="clip")  # scaled evidence after the update
        for c in range(C):
            e[c] *= g[self._group[c]]  # -> evidence
        total = np.add.reduce(e, axis=0)
        # argmax over classes: the class id goes into the low mantissa bits of each non-negative float32 (its bit
        # pattern orders like its value), so one maximum gives the best value (to 1e-6) and its class.
        ek = e.view(np.int32)
        np.bitwise_and(ek, ~self._id_mask, out=ek)
        ek |= self._class_ids
        top_key = np.maximum.reduce(ek, axis=0)
        self._classes[idx] = top_key & self._id_mask
        top = (top_key & ~self._id_mask).view(np.float32)
        np.divide(top, total, out=top, where=total > 0)
        self._confidence[idx] = top

    # ---- outputs -----------------------------------------------------------------------
    def view(self, copy: bool = False) -> MapView:
        """The fused map in the OccupancyGrid layout (arrays reused between calls unless ``copy``)."""
        n = self.window.n
        cl = self.window.unroll(self._classes.reshape(n, n), self._out_classes)
        cf = self.window.unroll(self._confidence.reshape(n, n), self._out_confidence)
        if copy:
            cl, cf = cl.copy(), cf.copy()
        return MapView(cl, cf, self.window.origin_xy_m, self.ground_z_m, self.window.cell_m)

    def evidence_at(self, xy_m: tuple[float, float] | np.ndarray) -> np.ndarray:
        """(C,) evidence of the cell containing odom point ``xy_m`` (zeros outside the window)."""
        gx, gy, inside = self.window.cell_of_xy(np.asarray(xy_m, dtype=np.float64).reshape(1, 2))
        if not inside[0]:
            return np.zeros(self.num_classes, np.float32)
        i = self.window.storage_index(gx, gy)[0]
        return self._scaled[:, i] * self._scale[self._group, i]

    def lookup(self, xy_m: np.ndarray) -> np.ndarray:
        """Fused class (N,) uint8 of odom points ``xy_m`` (N, 2); 255 outside the window or unknown."""
        gx, gy, inside = self.window.cell_of_xy(xy_m)
        out = np.full(gx.shape, IGNORE_ID, np.uint8)
        out[inside] = self._classes[self.window.storage_index(gx[inside], gy[inside])]
        return out
