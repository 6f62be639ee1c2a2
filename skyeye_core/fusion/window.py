"""The rolling window of the odom-frame map and where a frame's BEV cells land in it (numpy + cv2.warpAffine).

Map cells lie on one lattice fixed in the odom frame: cell ``(gx, gy)`` covers odom
``x in [gx*c, (gx+1)*c)``, ``y in [gy*c, (gy+1)*c)`` with ``c`` the model grid's BEV cell
(``GridSpec.bev_cell_m``). The window holds ``n x n`` of them, ``gx in [ox, ox + n)``,
``gy in [oy, oy + n)``; its lower-left corner ``(ox*c, oy*c)`` is the OccupancyGrid origin.
Storage is a ring: cell ``(gx, gy)`` lives at storage ``(gy mod n, gx mod n)``, so moving the
window by whole cells moves no data; only the rows/columns that leave are cleared (and are the
ones that enter). Views of the window (what is published) use the layout of
``nav_msgs/OccupancyGrid`` data: rows along odom +y from ``oy``, columns along odom +x from ``ox``.

A frame's BEV (tensor view ``(Z, X)`` on a :class:`~skyeye_core.geometry.GridSpec`) lies on the
ground of its grid frame: grid point ``(x, ground_y_m, z)`` (grid axes = camera axes, y down,
``ground_y_m`` = camera height). ``T_odom_grid`` carries it into odom; the map is the odom x-y
plane. Each map cell takes the frame's cell that contains the map cell's centre (inverse mapping:
no holes, no double counting).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..geometry import GridSpec, is_rigid, transform_points

__all__ = ["RollingWindow", "ground_affine", "FrameSamples"]


def ground_affine(T_odom_grid: np.ndarray, ground_y_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A (2, 2), b (2,))`` with odom ``xy = A @ (x_grid, z_grid) + b`` for ground points of the grid frame.

    Raises:
        InputError: ``T_odom_grid`` is not a finite rigid transform, or its ground plane is seen edge-on
            (the grid's x-z plane is nearly vertical in odom: ``|det A| < 0.5``).
    """
    T = np.asarray(T_odom_grid, dtype=np.float64)
    if T.shape != (4, 4) or not is_rigid(T, tol=1e-4):
        raise InputError(f"T_odom_grid: expected a finite rigid 4x4 transform, got {T.tolist() if T.size == 16 else T.shape}")
    R = T[:3, :3]
    A = R[:2][:, [0, 2]]
    if abs(np.linalg.det(A)) < 0.5:
        raise InputError("T_odom_grid: the grid's ground plane is tilted more than 60 degrees from the odom x-y plane")
    b = R[:2, 1] * float(ground_y_m) + T[:2, 3]
    return A, b


class FrameSamples:
    """Map cells covered by one frame: ``idx`` (N,) int32 storage indices, ``k`` (N,) uint8 class ids,
    ``w`` (N,) float32 weights of the frame cell each one takes."""

    __slots__ = ("idx", "k", "w")

    def __init__(self, idx: np.ndarray, k: np.ndarray, w: np.ndarray) -> None:
        self.idx, self.k, self.w = idx, k, w

    @classmethod
    def empty(cls) -> FrameSamples:
        return cls(np.zeros(0, np.int32), np.zeros(0, np.uint8), np.zeros(0, np.float32))


class RollingWindow:
    """Geometry and ring bookkeeping of an ``n x n`` map of cell ``cell_m`` in the odom frame.

    Args:
        cell_m: cell edge, metres (the model grid's ``bev_cell_m``).
        size_m: map edge, metres; ``n = round(size_m / cell_m)``.
    """

    def __init__(self, cell_m: float, size_m: float) -> None:
        if not (cell_m > 0 and math.isfinite(cell_m)):
            raise InputError(f"RollingWindow: cell_m must be > 0, got {cell_m}")
        self.cell_m = float(cell_m)
        self.n = max(1, int(round(size_m / cell_m)))
        self.ox = 0  # global index of the window's first column (odom x)
        self.oy = 0  # global index of the window's first row (odom y)
        self._k_store = None
        self._w_store = None

    # ---- window position ---------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` = ``(n, n)``."""
        return (self.n, self.n)

    @property
    def origin_xy_m(self) -> tuple[float, float]:
        """Odom (x, y) of the window's lower-left cell corner (the OccupancyGrid origin)."""
        return (self.ox * self.cell_m, self.oy * self.cell_m)

    def origin_for(self, centre_xy_m: tuple[float, float] | np.ndarray) -> tuple[int, int]:
        """Window origin ``(ox, oy)`` that puts ``centre_xy_m`` in the window's central cell."""
        gx = math.floor(float(centre_xy_m[0]) / self.cell_m)
        gy = math.floor(float(centre_xy_m[1]) / self.cell_m)
        return gx - self.n // 2, gy - self.n // 2

    def move_to(self, ox: int, oy: int) -> tuple[list[slice], list[slice]]:
        """Move the window to origin ``(ox, oy)``; returns the storage ``(row slices, column slices)``
        that now hold cells new to the window and must be cleared (everything when it jumps >= n)."""
        dx, dy = int(ox) - self.ox, int(oy) - self.oy
        self.ox, self.oy = int(ox), int(oy)
        n = self.n
        if abs(dx) >= n or abs(dy) >= n:
            return [slice(0, n)], []
        cols = self._ring_slices(self.ox + n - dx if dx > 0 else self.ox, abs(dx)) if dx else []
        rows = self._ring_slices(self.oy + n - dy if dy > 0 else self.oy, abs(dy)) if dy else []
        return rows, cols

    def _ring_slices(self, g0: int, count: int) -> list[slice]:
        """Storage slices of ``count`` consecutive global indices starting at ``g0``."""
        s = g0 % self.n
        if s + count <= self.n:
            return [slice(s, s + count)]
        return [slice(s, self.n), slice(0, s + count - self.n)]

    def unroll(self, storage: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The window view (rows = +y from ``oy``, cols = +x from ``ox``) of ring ``storage`` (n, n, ...)."""
        n = self.n
        r, c = self.oy % n, self.ox % n
        if out is None:
            out = np.empty_like(storage)
        out[: n - r, : n - c] = storage[r:, c:]
        out[: n - r, n - c:] = storage[r:, :c]
        out[n - r:, : n - c] = storage[:r, c:]
        out[n - r:, n - c:] = storage[:r, :c]
        return out

    def storage_index(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """Flat storage indices (int64) of global cells inside the window."""
        return (np.asarray(gy) % self.n) * self.n + (np.asarray(gx) % self.n)

    def cell_of_xy(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Global ``(gx, gy)`` of odom points ``xy_m`` (N, 2) and whether they are inside the window."""
        p = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        gx = np.floor(p[:, 0] / self.cell_m).astype(np.int64)
        gy = np.floor(p[:, 1] / self.cell_m).astype(np.int64)
        inside = (gx >= self.ox) & (gx < self.ox + self.n) & (gy >= self.oy) & (gy < self.oy + self.n)
        return gx, gy, inside

    # ---- where a frame lands ---------------------------------------------------------
    def sample_frame(self, grid: GridSpec, classes_zx: np.ndarray, weight_zx: np.ndarray, T_odom_grid: np.ndarray,
                     ground_y_m: float, rows_cols: tuple[np.ndarray, np.ndarray] | None = None) -> FrameSamples:
        """The window cells whose centre falls in an observed cell of the frame, with that cell's class and weight.

        Args:
            grid: the frame's GridSpec (``bev_shape_zx`` = ``classes_zx.shape``).
            classes_zx: uint8 (Z, X) tensor view, 255 where the frame has no observation.
            weight_zx: float32 (Z, X) weight of each cell's observation.
            T_odom_grid: (4, 4) pose of the frame's grid frame in odom at the frame's stamp.
            ground_y_m: grid-frame y of the ground (the camera height).
            rows_cols: the (Z, X) indices of rows and columns holding any observation (computed if None).
        Returns:
            :class:`FrameSamples`: storage index ``idx``, class ``k`` and weight ``w`` of each covered map cell.
        """
        import cv2  # nearest-neighbour affine resampling (exact cell lookups, ~0.2 ms for a lite frame)

        nz, nx = grid.bev_shape_zx
        if classes_zx.shape != (nz, nx) or weight_zx.shape != (nz, nx):
            raise InputError(f"BEV frame has shape {classes_zx.shape}; expected the grid's (Z, X) = {(nz, nx)}")
        if rows_cols is None:
            obs = classes_zx != 255
            rows_cols = (np.flatnonzero(obs.any(axis=1)), np.flatnonzero(obs.any(axis=0)))
        rows_any, cols_any = rows_cols
        if rows_any.size == 0:
            return FrameSamples.empty()
        A, b = ground_affine(T_odom_grid, ground_y_m)
        c_src = grid.bev_cell_m
        # Bounding box, in global map cells, of the frame's observed sub-rectangle.
        x0 = grid.x_min_m + cols_any[0] * c_src
        x1 = grid.x_min_m + (cols_any[-1] + 1) * c_src
        z0 = grid.z_min_m + rows_any[0] * c_src
        z1 = grid.z_min_m + (rows_any[-1] + 1) * c_src
        corners = np.array([[x0, z0], [x1, z0], [x0, z1], [x1, z1]]) @ A.T + b
        c = self.cell_m
        gx0 = max(self.ox, math.floor(corners[:, 0].min() / c))
        gx1 = min(self.ox + self.n, math.floor(corners[:, 0].max() / c) + 1)
        gy0 = max(self.oy, math.floor(corners[:, 1].min() / c))
        gy1 = min(self.oy + self.n, math.floor(corners[:, 1].max() / c) + 1)
        if gx1 <= gx0 or gy1 <= gy0:
            return FrameSamples.empty()
        # Map cell (gx, gy), centre p = ((gx + 0.5) c, (gy + 0.5) c), takes the frame cell containing
        # (x_g, z_g) = Ainv @ (p - b). In OpenCV pixel-centre coordinates u = (x_g - x_min) / c_src - 0.5 the
        # nearest pixel is floor(u + 0.5) = that cell's index, so each ring piece of the box is one inverse
        # affine warp written straight into the storage-shaped scratch arrays (no per-cell index arithmetic).
        Ai = np.linalg.inv(A) * (c / c_src)
        base = np.array([grid.x_min_m, grid.z_min_m]) / c_src + 0.5
        flags = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
        k_store, w_store = self._scratch()
        k_store.fill(255)
        for r_sl, gyp in self._pieces(gy0, gy1):
            for c_sl, gxp in self._pieces(gx0, gx1):
                p0 = np.array([(gxp + 0.5) * c - b[0], (gyp + 0.5) * c - b[1]]) / c
                off = Ai @ p0 - base
                M = np.array([[Ai[0, 0], Ai[0, 1], off[0]], [Ai[1, 0], Ai[1, 1], off[1]]])
                size = (c_sl.stop - c_sl.start, r_sl.stop - r_sl.start)
                cv2.warpAffine(classes_zx, M, size, dst=k_store[r_sl, c_sl], flags=flags,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=255)
                cv2.warpAffine(weight_zx, M, size, dst=w_store[r_sl, c_sl], flags=flags,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        k_flat = k_store.reshape(-1)
        idx = np.flatnonzero(k_flat != 255)
        return FrameSamples(idx, k_flat[idx], w_store.reshape(-1)[idx])

    def _pieces(self, g0: int, g1: int) -> list[tuple[slice, int]]:
        """Storage slices of global indices [g0, g1) (at most two: the ring wraps), with each one's first index."""
        s = g0 % self.n
        if s + (g1 - g0) <= self.n:
            return [(slice(s, s + g1 - g0), g0)]
        first = self.n - s
        return [(slice(s, self.n), g0), (slice(0, g1 - g0 - first), g0 + first)]

    def _scratch(self) -> tuple[np.ndarray, np.ndarray]:
        """Storage-shaped scratch arrays (n, n) uint8 and float32, allocated once."""
        if getattr(self, "_k_store", None) is None:
            self._k_store = np.full((self.n, self.n), 255, np.uint8)
            self._w_store = np.zeros((self.n, self.n), np.float32)
        return self._k_store, self._w_store

    def centre_point(self, T_odom_grid: np.ndarray, ahead_m: float) -> np.ndarray:
        """Odom (x, y) ``ahead_m`` in front of the grid origin along its forward (+z) axis on the ground."""
        T = np.asarray(T_odom_grid, dtype=np.float64)
        fwd = T[:2, 2]
        norm = float(np.linalg.norm(fwd))
        fwd = fwd / norm if norm > 1e-6 else np.zeros(2)
        return transform_points(T, np.zeros((1, 3)))[0, :2] + ahead_m * fwd
