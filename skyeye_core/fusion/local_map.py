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

Per frame the work is proportional to the observed cells and independent of the number of classes C: the state
is cell-major (each cell's C scaled evidences and its 8 bookkeeping values are adjacent in memory), each group keeps
its best class and that class's scaled evidence incrementally (a decay scales a whole group, so only the observed
class can overtake its group's best), and the sum over classes is kept per group, so an observation reads and
writes one evidence value and one 32-byte record instead of C values (issue 19; docs/fusion.md gives the tolerance
against the previous implementation, which tests/core/fusion keeps as the reference).

Memory is fixed by the map size and the frame shape (``n*n*(4*C + 42)`` bytes plus ``88*(Z+2)*(X+2)`` of work
arrays: 33.4 MB at the lite grid for 80 m): the window re-centres by whole cells on a ring buffer, clearing only
the cells that enter.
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
# Columns of the per-cell record ``_aux`` (n*n, 8) float32; group 0 = static, 1 = dynamic.
_G0, _G1, _SUM0, _SUM1, _TOP0, _TOP1, _BEST0, _BEST1 = range(8)
_AUX_INIT = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], np.float32)  # best ids are set per class list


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
        nn, C = self.window.n ** 2, self.num_classes
        self.decay = decay_table(self.config, self.class_names)  # (C,) per-class retention, for reference
        # Evidence e_c = S[cell, c] * G[cell, group(c)]: one decay scale per group (static, dynamic) and cell, so an
        # observation multiplies 2 scales and adds to one S entry. Per cell and group the record ``_aux`` also keeps
        # the sum of S over the group's classes, the group's best class and its S (see the module docstring).
        dyn = {BEV_CLASSES[i] for i in BEV_DYNAMIC}
        self._group = np.array([1 if name in dyn else 0 for name in self.class_names], np.intp)  # (C,)
        self._members = tuple(np.flatnonzero(self._group == j) for j in (0, 1))
        self._group_decay = np.array([self.config.decay_static, self.config.decay_dynamic], np.float32)
        self._aux_init = _AUX_INIT.copy()
        for j in (0, 1):  # an empty group keeps TOP = 0 and never wins
            self._aux_init[_BEST0 + j] = self._members[j][0] if self._members[j].size else 0
        self._scaled = np.zeros((nn, C), np.float32)  # S, cell-major
        self._aux = np.empty((nn, 8), np.float32)
        self._aux[:] = self._aux_init
        self._aux_rows = self._aux.view(np.dtype((np.void, self._aux.itemsize * 8))).reshape(-1)  # (n*n,) records
        self._id_lut = np.full(256, IGNORE_ID, np.uint8)  # ids the model does not list -> no observation
        self._id_lut[: self.num_classes] = np.arange(self.num_classes)
        self._dyn_lut = np.zeros(256, np.uint8)  # class id -> 1 for the dynamic group
        self._dyn_lut[: self.num_classes] = self._group
        self._ones = np.ones(grid.bev_shape_zx, np.float32)  # the weights when no confidence is given
        # Work arrays for the most map cells one frame can cover (the lattice points in a Z x X rectangle of the
        # same cell size: at most (Z + 1)(X + 1)), allocated once: fresh multi-MB temporaries would cost page faults
        # every frame.
        nz, nx = grid.bev_shape_zx
        self._alloc_work(min(nn, (nz + 2) * (nx + 2)))
        self._classes = np.full(nn, IGNORE_ID, np.uint8)
        self._confidence = np.zeros(nn, np.float32)
        self._out_classes = np.empty(self.window.shape, np.uint8)
        self._out_confidence = np.empty(self.window.shape, np.float32)
        self.ground_z_m = 0.0
        self.frames = 0
        self.started = False

    def _alloc_work(self, cells: int) -> None:
        self._work_rec = np.empty((cells, 8), np.float32)
        self._work_soa = np.empty(8 * cells, np.float32)
        self._work_i = np.empty(cells, np.intp)
        self._work_f = np.empty((4, cells), np.float32)

    # ---- state ---------------------------------------------------------------------
    @property
    def nbytes(self) -> int:
        """Bytes held by the map's arrays (fixed by the size, never by the drive's length)."""
        return sum(a.nbytes for a in (self._scaled, self._aux, self._classes, self._confidence, self._out_classes,
                                      self._out_confidence, self._work_rec, self._work_soa, self._work_i,
                                      self._work_f))

    def reset(self) -> None:
        """Forget everything (after an odometry jump); the next update places the window again."""
        self._scaled.fill(0.0)
        self._aux[:] = self._aux_init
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
        sc = self._scaled.reshape(n, n, -1)
        aux = self._aux.reshape(n, n, 8)
        cl = self._classes.reshape(n, n)
        cf = self._confidence.reshape(n, n)
        for r in rows:
            sc[r], aux[r], cl[r], cf[r] = 0.0, self._aux_init, IGNORE_ID, 0.0
        for c in cols:
            sc[:, c], aux[:, c], cl[:, c], cf[:, c] = 0.0, self._aux_init, IGNORE_ID, 0.0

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
            conf = self._ones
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
        affine = ground_affine(T, ground_y_m)  # validates the pose before anything changes (once per frame)
        if recentre or not self.started:
            self.recentre(self.window.centre_point(T, self.config.centre_ahead_m))
        self.ground_z_m = float(T[2, 1] * ground_y_m + T[2, 3])
        s = self.window.sample_frame(self.grid, cls, conf, T, ground_y_m, affine=affine)
        self.frames += 1
        if s.idx.size:
            self._fuse(s.idx, s.k, s.w)
        return int(s.idx.size)

    def _fuse(self, idx: np.ndarray, k: np.ndarray, w: np.ndarray) -> None:
        """Apply one observation (class ``k`` (N,) uint8, weight ``w`` (N,) float32) to each storage cell ``idx``
        (N,) (distinct cells): 2 decay scales, 1 evidence entry and the group's sum and best per cell.

        The cells are split by the observed class's group, so every step is plain arithmetic on contiguous
        vectors (no per-cell select); the records are gathered whole (32 bytes per cell), transposed to 8 planes
        for the arithmetic and scattered back whole.
        """
        dyn = cv2.LUT(k, self._dyn_lut).reshape(-1).view(bool)
        n_dyn = int(np.count_nonzero(dyn))
        if n_dyn == 0 or n_dyn == idx.size:
            self._fuse_group(int(n_dyn > 0), idx, k, w)
            return
        stat = ~dyn
        self._fuse_group(0, idx[stat], k[stat], w[stat])
        self._fuse_group(1, idx[dyn], k[dyn], w[dyn])

    def _fuse_group(self, j: int, idx: np.ndarray, k: np.ndarray, w: np.ndarray) -> None:
        """:meth:`_fuse` for cells whose observed class is in group ``j`` (0 static, 1 dynamic)."""
        N, C = idx.size, self.num_classes
        if N > self._work_i.size:  # never for a frame on the map's own cell size; kept for safety
            self._alloc_work(self._classes.size)
        rec = self._work_rec[:N]  # (N, 8) records of the observed cells
        np.take(self._aux, idx, axis=0, out=rec, mode="clip")
        planes = self._work_soa[: 8 * N].reshape(8, N)
        cv2.transpose(rec, planes)
        g0, g1, sum0, sum1, top0, top1, best0, best1 = planes
        g0 *= self._group_decay[0]
        g1 *= self._group_decay[1]
        if min(g0.min(), g1.min()) < _RENORM_BELOW:  # fold the scales into S (rare: ~90 observations at decay 0.6)
            self._fold(idx, planes)
        f0, f1, f2, f3 = (v[:N] for v in self._work_f)
        inc = np.divide(w, planes[_G0 + j], out=f0)  # the vote in S units
        flat = self._work_i[:N]
        np.multiply(idx, C, out=flat)
        flat += k
        sf = self._scaled.reshape(-1)
        sk = np.take(sf, flat, out=f1)
        sk += inc
        sf[flat] = sk
        planes[_SUM0 + j] += inc
        # Only k can overtake its group's best (a decay scales the whole group); ties go to the higher class id, as
        # an argmax over ids. Class ids are small integers in float32: the arithmetic select below is exact.
        top, best = planes[_TOP0 + j], planes[_BEST0 + j]
        kf = f2
        np.copyto(kf, k)
        over = (sk > top) | ((sk == top) & (kf > best))
        np.maximum(top, sk, out=top)
        kf -= best
        kf *= over
        best += kf
        # Fused class and confidence from the two groups' bests and sums.
        e0 = np.multiply(top0, g0, out=f1)
        e1 = np.multiply(top1, g1, out=f2)
        pick1 = (e1 > e0) | ((e1 == e0) & (best1 > best0))
        cls = np.subtract(best1, best0, out=f3)
        cls *= pick1
        cls += best0
        self._classes[idx] = cls
        total = np.multiply(sum0, g0, out=f0)
        np.multiply(sum1, g1, out=f3)
        total += f3
        np.maximum(e0, e1, out=e0)
        np.divide(e0, total, out=e0, where=total > 0)
        np.minimum(e0, 1.0, out=e0)
        self._confidence[idx] = e0
        cv2.transpose(planes, rec)
        np.put(self._aux_rows, idx, rec.view(self._aux_rows.dtype).reshape(-1))  # whole records: 3x a row setitem

    def _fold(self, idx: np.ndarray, planes: np.ndarray) -> None:
        """Fold tiny decay scales of the (8, N) record ``planes`` of storage cells ``idx`` into S, sums and tops."""
        low = np.flatnonzero(np.minimum(planes[_G0], planes[_G1]) < _RENORM_BELOW)
        cells = idx[low]
        for j in (0, 1):
            g = planes[_G0 + j, low]
            if self._members[j].size:
                self._scaled[np.ix_(cells, self._members[j])] *= g[:, None]
            planes[_SUM0 + j, low] *= g
            planes[_TOP0 + j, low] *= g
            planes[_G0 + j, low] = 1.0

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
        return self._scaled[i] * self._aux[i, _G0 + self._group]

    def lookup(self, xy_m: np.ndarray) -> np.ndarray:
        """Fused class (N,) uint8 of odom points ``xy_m`` (N, 2); 255 outside the window or unknown."""
        gx, gy, inside = self.window.cell_of_xy(xy_m)
        out = np.full(gx.shape, IGNORE_ID, np.uint8)
        out[inside] = self._classes[self.window.storage_index(gx[inside], gy[inside])]
        return out
