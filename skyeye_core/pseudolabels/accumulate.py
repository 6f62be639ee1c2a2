"""Step 2, accumulate: per-frame voxel downsampling and the union of the window's clouds in the t0 camera.

Each source frame is lifted once and downsampled to one point per (voxel, class) in its own camera frame, so a
window's cloud holds at most ``frames x voxels-in-view`` points whatever the image size (the memory bound).
Voxels are the BEV cell in x and z and coarser in y (camera down: votes are per BEV column, and a facade would
otherwise put a hundred points in every cell).
The cloud is then carried into t0 with ``T_cam0_cami = inv(T_odom_cam0) @ T_odom_cami``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..classes import BEV_STATIC, bev_id
from ..geometry import T_cam0_cami, levelled_T_grid_cam
from .lift import ground_filter_mask, lift_labels

# T_cam0_cami and levelled_T_grid_cam live in skyeye_core.geometry.frames; re-exported here for the callers that
# accumulate clouds with them
__all__ = ["FrameCloud", "voxel_downsample", "extrude_behind", "frame_cloud", "accumulate", "T_cam0_cami", "levelled_T_grid_cam"]


@dataclass(frozen=True)
class FrameCloud:
    """Semantic cloud of one frame in its own camera optical frame.

    Attributes:
        points: (N, 3) float32 metres.
        bev_ids: (N,) uint8 BEV class ids.
        counts: (N,) int32 lifted pixels merged into each point.
    """

    points: np.ndarray
    bev_ids: np.ndarray
    counts: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    @property
    def nbytes(self) -> int:
        return self.points.nbytes + self.bev_ids.nbytes + self.counts.nbytes


def voxel_downsample(
    points: np.ndarray, bev_ids: np.ndarray, voxel_m: float | tuple[float, float, float], counts: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One point per occupied (voxel, class): the first point of each, with summed counts.

    Args:
        points: (N, 3) metres; bev_ids: (N,) uint8; counts: (N,) weights (default 1 each).
        voxel_m: voxel edge, metres: one number, or (3,) edges along x, y, z.
    Returns:
        ``(points (M, 3) float32, bev_ids (M,) uint8, counts (M,) int32)``, M <= N, sorted by voxel key.
    """
    n = len(points)
    if n == 0:
        return points.reshape(0, 3).astype(np.float32), bev_ids[:0].astype(np.uint8), np.zeros(0, np.int32)
    q = np.floor(points / np.asarray(voxel_m, dtype=np.float32)).astype(np.int64)
    q -= q.min(axis=0)
    span = q.max(axis=0) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) * 256 >= 2**62:
        raise ValueError(f"voxel_downsample: extent {span} voxels of {voxel_m} m is too large")
    key = ((q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]) * 256 + bev_ids.astype(np.int64)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.ones(n, dtype=bool)
    first[1:] = ks[1:] != ks[:-1]
    starts = np.flatnonzero(first)
    idx = order[starts]
    w = np.ones(n, dtype=np.int64) if counts is None else np.asarray(counts, dtype=np.int64)
    summed = np.add.reduceat(w[order], starts)
    return points[idx].astype(np.float32, copy=False), bev_ids[idx].astype(np.uint8), summed.astype(np.int32)


def extrude_behind(points: np.ndarray, bev_ids: np.ndarray, class_id: int, extrude_m: float,
                   step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Copies of the ``class_id`` points pushed ``step_m, 2 step_m, ..., <= extrude_m`` further along their ray's
    horizontal direction (camera x-z plane; the height y is kept): the space a facade hides is most likely more of
    it (a building's footprint, not its front face). Other points are returned unchanged.

    Args:
        points: (N, 3) camera-frame points (x right, y down, z forward), metres; bev_ids: (N,) uint8.
        extrude_m: the farthest push, metres (0 = none); step_m: the spacing of the copies (a BEV cell edge).
    Returns:
        ``(points (N + M, 3) float32, bev_ids (N + M,) uint8)``: the input first, then the M copies.
    """
    n_steps = int(np.floor(extrude_m / step_m + 1e-6)) if extrude_m > 0 else 0
    sel = np.flatnonzero(bev_ids == class_id)
    if n_steps == 0 or len(sel) == 0:
        return points, bev_ids
    p = points[sel].astype(np.float32, copy=False)
    r = np.hypot(p[:, 0], p[:, 2])
    ok = r > 1e-6
    p, r = p[ok], r[ok]
    dxz = np.zeros_like(p)
    dxz[:, 0] = p[:, 0] / r
    dxz[:, 2] = p[:, 2] / r
    k = np.arange(1, n_steps + 1, dtype=np.float32) * np.float32(step_m)  # (S,)
    copies = (p[None, :, :] + k[:, None, None] * dxz[None, :, :]).reshape(-1, 3)
    ids = np.full(len(copies), class_id, dtype=bev_ids.dtype)
    return np.concatenate([points, copies]).astype(np.float32, copy=False), np.concatenate([bev_ids, ids])


def frame_cloud(
    fv_labels: np.ndarray,
    depth_m: np.ndarray,
    K: np.ndarray,
    *,
    voxel_m: float | tuple[float, float, float],
    min_depth_m: float = 0.1,
    max_depth_m: float = 40.0,
    pixel_stride: int = 1,
    ground_filter: bool = True,
    ground_tolerance_m: float = 0.5,
    ground_tile_m: float = 2.0,
    ground_bin_m: float = 0.1,
    flat_depth: str = "depth",
    ground_plane_range_m: float = 20.0,
    static_column_m: float | None = None,
    building_extrude_m: float = 0.0,
) -> FrameCloud:
    """Lift, ground-filter and voxel-downsample one frame (see :func:`lift_labels`, :func:`ground_filter_mask`).

    ``flat_depth="ground_plane"`` first moves flat-class pixels onto the frame's fitted ground plane
    (:func:`skyeye_core.pseudolabels.ground_plane.depth_on_ground_plane`). ``static_column_m``: vertical voxel edge
    for the static classes (e.g. 100 m: one point per BEV column and class); None = ``voxel_m`` for all.
    ``building_extrude_m`` > 0: building points also vote the cells behind them (:func:`extrude_behind`, copies one
    x voxel edge apart), after the column votes so a facade's copies cost one column each.
    """
    if flat_depth == "ground_plane":
        from .ground_plane import depth_on_ground_plane

        depth_m = depth_on_ground_plane(fv_labels, depth_m, K, range_m=ground_plane_range_m, min_depth_m=min_depth_m,
                                        max_depth_m=max_depth_m)
    elif flat_depth != "depth":
        raise ValueError(f"flat_depth must be 'depth' or 'ground_plane', got {flat_depth!r}")
    pts, ids = lift_labels(
        fv_labels, depth_m, K, min_depth_m=min_depth_m, max_depth_m=max_depth_m, pixel_stride=pixel_stride
    )
    if ground_filter and len(pts):
        keep = ground_filter_mask(pts, ids, tolerance_m=ground_tolerance_m, tile_m=ground_tile_m, bin_m=ground_bin_m)
        pts, ids = pts[keep], ids[keep]
    v = np.broadcast_to(np.asarray(voxel_m, dtype=np.float64), (3,))  # voxel edges along x, y, z
    if static_column_m is not None and len(pts):
        # static classes vote in the BEV only: one point per (x, z) column and class, so a tall facade (or its
        # depth-noise smear) does not outvote the ground it stands on
        st = np.isin(ids, np.asarray(BEV_STATIC, dtype=ids.dtype))
        ps, is_, cs = voxel_downsample(pts[st], ids[st], (v[0], static_column_m, v[2]))
        if building_extrude_m > 0:
            n0 = len(ps)
            ps, is_ = extrude_behind(ps, is_, bev_id("building"), building_extrude_m, float(v[0]))
            cs = np.concatenate([cs, np.ones(len(ps) - n0, np.int32)])
            ps, is_, cs = voxel_downsample(ps, is_, (v[0], static_column_m, v[2]), cs)
        pd, id_, cd = voxel_downsample(pts[~st], ids[~st], voxel_m)
        return FrameCloud(np.concatenate([ps, pd]), np.concatenate([is_, id_]), np.concatenate([cs, cd]))
    if building_extrude_m > 0 and len(pts):
        pts, ids = extrude_behind(pts, ids, bev_id("building"), building_extrude_m, float(v[0]))
    p, i, c = voxel_downsample(pts, ids, voxel_m)
    return FrameCloud(p, i, c)


def accumulate(clouds: list[FrameCloud], T_cam0_list: list[np.ndarray]) -> FrameCloud:
    """Union of ``clouds`` carried into t0 by ``T_cam0_list[k]`` (each (4, 4) ``T_cam0_cami``).

    Returns a :class:`FrameCloud` in the t0 camera frame (float32 points).
    """
    if len(clouds) != len(T_cam0_list):
        raise ValueError(f"accumulate: {len(clouds)} clouds but {len(T_cam0_list)} transforms")
    total = sum(len(c) for c in clouds)
    pts = np.empty((total, 3), dtype=np.float32)
    ids = np.empty(total, dtype=np.uint8)
    cnt = np.empty(total, dtype=np.int32)
    o = 0
    for c, T in zip(clouds, T_cam0_list):
        n = len(c)
        if n == 0:
            continue
        T = np.asarray(T, dtype=np.float64)
        RT = np.ascontiguousarray(T[:3, :3].T, dtype=np.float32)  # a transposed view takes a slow matmul path
        t = T[:3, 3].astype(np.float32)
        np.matmul(c.points, RT, out=pts[o : o + n])
        pts[o : o + n] += t
        ids[o : o + n] = c.bev_ids
        cnt[o : o + n] = c.counts
        o += n
    return FrameCloud(pts, ids, cnt)
