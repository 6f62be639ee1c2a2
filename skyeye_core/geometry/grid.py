"""The voxel grid and BEV grid: one frozen ``GridSpec`` owns every number.

The grid frame has the axes of the camera optical frame (x right, y down, z forward),
optionally levelled by a known camera pitch/roll. Voxel tensors are ``(B, C, Z, Y, X)``;
BEV tensors ``(B, C, Z, X)`` with z index 0 nearest the camera and x index 0 at the left
edge (most negative x). Each BEV cell is ``bev_subdiv`` x ``bev_subdiv`` of a voxel column.

Continuous voxel-index coordinates put voxel centres on integers: voxel ``i`` spans
``[x_min + i*voxel_m, x_min + (i+1)*voxel_m)`` and its centre is index ``i``
(``T_voxel_grid`` maps grid metres to these coordinates). The same holds for BEV cells.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["GridSpec", "PAPER_GRID", "LITE_GRID", "NAMED_GRIDS", "bev_fov_mask"]

_PAPER_BEV_CELL_M = 25.0 / 336.0  # cam_z / f of the official config: 0.074405 m
_PAPER_VOXEL_M = _PAPER_BEV_CELL_M * 8  # 0.595238 m


@dataclass(frozen=True)
class GridSpec:
    """Extents and resolution of the voxel grid and of the BEV map derived from it.

    Attributes:
        x_min_m: left edge of the grid (camera x, right positive), metres.
        y_min_m: top edge (camera y, down positive; -17 m is 17 m above the camera).
        z_min_m: near edge (camera z, forward), metres.
        voxel_m: isotropic voxel edge, metres.
        num_x, num_y, num_z: voxel counts along x, y, z.
        bev_subdiv: BEV cells per voxel edge (BEV cell = voxel_m / bev_subdiv).
    """

    x_min_m: float
    y_min_m: float
    z_min_m: float
    voxel_m: float
    num_x: int
    num_y: int
    num_z: int
    bev_subdiv: int = 8

    def __post_init__(self) -> None:
        if not (self.voxel_m > 0 and math.isfinite(self.voxel_m)):
            raise ValueError(f"GridSpec.voxel_m must be > 0, got {self.voxel_m}")
        for name in ("num_x", "num_y", "num_z", "bev_subdiv"):
            v = getattr(self, name)
            if not isinstance(v, int) or v <= 0:
                raise ValueError(f"GridSpec.{name} must be a positive int, got {v!r}")
        for name in ("x_min_m", "y_min_m", "z_min_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"GridSpec.{name} must be finite")

    # ---- construction -------------------------------------------------------------
    @classmethod
    def from_extents(
        cls,
        x_range_m: tuple[float, float],
        y_range_m: tuple[float, float],
        z_range_m: tuple[float, float],
        voxel_m: float,
        bev_subdiv: int = 8,
    ) -> GridSpec:
        """Grid covering the given ranges: x and z rounded to whole voxels, y rounded up."""
        nx = int(round((x_range_m[1] - x_range_m[0]) / voxel_m))
        nz = int(round((z_range_m[1] - z_range_m[0]) / voxel_m))
        ny = int(math.ceil((y_range_m[1] - y_range_m[0]) / voxel_m - 1e-9))
        return cls(float(x_range_m[0]), float(y_range_m[0]), float(z_range_m[0]), float(voxel_m), nx, ny, nz, bev_subdiv)

    @classmethod
    def from_dict(cls, d: dict) -> GridSpec:
        """Inverse of :meth:`to_dict` (through :func:`skyeye_core.config.config_from_dict`: unknown
        keys are an error); integral floats (``200.0``) are accepted for the counts."""
        from ..config import config_from_dict

        kw = dict(d)
        for k in ("num_x", "num_y", "num_z", "bev_subdiv"):
            if isinstance(kw.get(k), float) and float(kw[k]).is_integer():
                kw[k] = int(kw[k])
        return config_from_dict(cls, kw, "GridSpec")

    def to_dict(self) -> dict:
        """Plain dict of the defining fields (JSON/YAML friendly)."""
        return asdict(self)

    def coarsened(self, factor: int) -> GridSpec:
        """Same extents with voxels ``factor`` times larger (counts divided; must divide)."""
        for n in (self.num_x, self.num_z):
            if n % factor:
                raise ValueError(f"GridSpec.coarsened: {n} voxels not divisible by {factor}")
        return GridSpec(
            self.x_min_m, self.y_min_m, self.z_min_m, self.voxel_m * factor,
            self.num_x // factor, int(math.ceil(self.num_y / factor)), self.num_z // factor, self.bev_subdiv,
        )

    # ---- derived extents ----------------------------------------------------------
    @property
    def x_max_m(self) -> float:
        return self.x_min_m + self.num_x * self.voxel_m

    @property
    def y_max_m(self) -> float:
        return self.y_min_m + self.num_y * self.voxel_m

    @property
    def z_max_m(self) -> float:
        return self.z_min_m + self.num_z * self.voxel_m

    @property
    def bev_cell_m(self) -> float:
        """Edge of one BEV cell in metres."""
        return self.voxel_m / self.bev_subdiv

    @property
    def voxel_shape_zyx(self) -> tuple[int, int, int]:
        """Voxel tensor spatial shape ``(Z, Y, X)``."""
        return (self.num_z, self.num_y, self.num_x)

    @property
    def bev_shape_zx(self) -> tuple[int, int]:
        """BEV tensor shape ``(Z, X)`` (rows forward from the camera, columns left to right)."""
        return (self.num_z * self.bev_subdiv, self.num_x * self.bev_subdiv)

    @property
    def num_voxels(self) -> int:
        return self.num_x * self.num_y * self.num_z

    # ---- cell centres -------------------------------------------------------------
    def voxel_centres_m(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centres along each axis: ``(x (X,), y (Y,), z (Z,))`` metres."""
        v = self.voxel_m
        return (
            self.x_min_m + (np.arange(self.num_x) + 0.5) * v,
            self.y_min_m + (np.arange(self.num_y) + 0.5) * v,
            self.z_min_m + (np.arange(self.num_z) + 0.5) * v,
        )

    def bev_centres_m(self) -> tuple[np.ndarray, np.ndarray]:
        """BEV cell centres: ``(x (X_bev,), z (Z_bev,))`` metres."""
        c = self.bev_cell_m
        nz, nx = self.bev_shape_zx
        return self.x_min_m + (np.arange(nx) + 0.5) * c, self.z_min_m + (np.arange(nz) + 0.5) * c

    def T_voxel_grid(self) -> np.ndarray:
        """4x4 affine map from grid metres (x, y, z) to continuous voxel indices (ix, iy, iz).

        Voxel centres sit on integer indices. Not rigid (it scales by 1/voxel_m).
        """
        s = 1.0 / self.voxel_m
        T = np.diag([s, s, s, 1.0])
        T[:3, 3] = [-self.x_min_m * s - 0.5, -self.y_min_m * s - 0.5, -self.z_min_m * s - 0.5]
        return T

    def bev_cell_of(self, x_m: np.ndarray, z_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """BEV tensor indices ``(iz, ix, inside)`` of points at lateral ``x_m`` and forward ``z_m``."""
        c = self.bev_cell_m
        ix = np.floor((np.asarray(x_m) - self.x_min_m) / c).astype(np.int64)
        iz = np.floor((np.asarray(z_m) - self.z_min_m) / c).astype(np.int64)
        nz, nx = self.bev_shape_zx
        inside = (ix >= 0) & (ix < nx) & (iz >= 0) & (iz < nz)
        return iz, ix, inside


# The paper grid (skyeye-reference.md section 1.3): 96 x 34 x 88 voxels of 0.595238 m,
# x in [-28.571, 28.571), y in [-17, 3.24), z in [0, 52.381); BEV 704 x 768 cells of 0.074405 m.
PAPER_GRID = GridSpec(
    x_min_m=-48 * _PAPER_VOXEL_M,
    y_min_m=-17.0,
    z_min_m=0.0,
    voxel_m=_PAPER_VOXEL_M,
    num_x=96,
    num_y=34,
    num_z=88,
    bev_subdiv=8,
)

# The lite grid: same extents, voxels twice as large (1.19 m): 48 x 17 x 44, BEV 352 x 384
# cells of 0.14881 m (exactly 2x2 paper BEV cells, so paper-grid GT downsamples exactly).
LITE_GRID = PAPER_GRID.coarsened(2)

# The grids a profile, an extract or a bag may name (``grid: lite``); defined here only.
NAMED_GRIDS: dict[str, GridSpec] = {"paper": PAPER_GRID, "lite": LITE_GRID}


def bev_fov_mask(grid: GridSpec, K: np.ndarray, image_wh: tuple[int, int]) -> np.ndarray:
    """BEV cells whose centre lies inside the camera's horizontal field of view.

    Args:
        grid: the grid (camera at x = 0, z = 0 of the grid frame).
        K: 3x3 intrinsics of an image of size ``image_wh`` (W, H).
    Returns:
        bool (Z_bev, X_bev): True where ``u = fx*x/z + cx`` falls inside [-0.5, W - 0.5).
    """
    x, z = grid.bev_centres_m()
    X, Z = np.meshgrid(x, z)  # (Z_bev, X_bev)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * X / Z + K[0, 2]
    return (Z > 0) & (u >= -0.5) & (u < image_wh[0] - 0.5)
