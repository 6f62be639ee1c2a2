"""One window -> one pseudolabel (skyeye-reference.md section 7.2).

:func:`pseudolabel_window` is pure: the t0 FV label, the window's lifted clouds (:class:`FrameCloud`, one per
source frame, each in its own camera frame) and their poses relative to t0 in, a ``(Z, X)`` uint8 BEV map in the
tensor view out (BEV ids, 255 = no label). :func:`skyeye_core.pseudolabels.runner.pseudolabel` runs it over an
extract directory (the runner imports this module, never the other way round).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..classes import BEV_DYNAMIC, BEV_STATIC, FV_CLASSES, IGNORE_ID, bev_id
from ..geometry import GridSpec, bev_fov_mask, inv_T
from .accumulate import FrameCloud, accumulate, frame_cloud
from .boxes import Box, box_from_cluster, rasterise_boxes
from .config import PseudolabelConfig
from .densify import cell_index, close_fill, majority_labels, vote_counts
from .dynamic_filter import dynamic_consistency_mask
from .ellipse import fit_ellipse_ransac
from .instances import cluster_points, voxel_representatives
from .merge import DYNAMIC_PAINT_ORDER, merge_layers, paint_point_cells

__all__ = ["WindowResult", "pseudolabel_window", "lift_frame", "FrameCloudCache"]

FV_DYNAMIC_IDS: tuple[int, ...] = tuple(FV_CLASSES.index(n) for n in ("person", "two_wheeler", "car", "truck"))


@dataclass(frozen=True)
class WindowResult:
    """Output of one window.

    Attributes:
        bev_zx: (Z, X) uint8 pseudolabel, tensor view (z = 0 nearest), BEV ids, 255 = no label.
        boxes: the dynamic boxes painted (grid-frame ground coordinates).
        stats: counts (points, clusters, ...) and per-step seconds.
    """

    bev_zx: np.ndarray
    boxes: tuple[Box, ...] = ()
    stats: dict = field(default_factory=dict)


def lift_frame(fv_labels: np.ndarray, depth_m: np.ndarray, K: np.ndarray, grid: GridSpec, cfg: PseudolabelConfig) -> FrameCloud:
    """Steps 1-2 for one source frame with ``cfg``'s lifting parameters (see :func:`frame_cloud`).

    With ``cfg.dynamic_max_depth_m`` the dynamic classes are lifted up to that range, the others up to
    ``cfg.max_depth_m``.
    """
    max_d = cfg.max_depth_m
    if cfg.dynamic_max_depth_m is not None and cfg.dynamic_max_depth_m != cfg.max_depth_m:
        max_d = max(cfg.max_depth_m, cfg.dynamic_max_depth_m)
        lut = np.full(256, cfg.max_depth_m, np.float32)
        lut[list(FV_DYNAMIC_IDS)] = cfg.dynamic_max_depth_m
        limit = lut[np.asarray(fv_labels, dtype=np.uint8)]
        depth_m = np.where(np.asarray(depth_m) <= limit, depth_m, 0.0).astype(np.float32)
    return frame_cloud(
        fv_labels, depth_m, K,
        voxel_m=cfg.voxel_for(grid.bev_cell_m),
        min_depth_m=cfg.min_depth_m,
        max_depth_m=max_d,
        pixel_stride=cfg.pixel_stride,
        ground_filter=cfg.ground_filter,
        ground_tolerance_m=cfg.ground_tolerance_m,
        ground_tile_m=cfg.ground_tile_m,
        ground_bin_m=cfg.ground_bin_m,
        flat_depth=cfg.flat_depth,
        ground_plane_range_m=cfg.ground_plane_range_m,
        static_column_m=1000.0 if cfg.static_column_votes else None,
        building_extrude_m=cfg.building_extrude_m,
    )


class FrameCloudCache:
    """Least-recently-used cache of lifted frames (windows of consecutive t0 share most of their frames).

    Args:
        loader: frame index -> FrameCloud, or None when the frame has no depth.
        capacity: frames kept (a window's size is enough for in-order processing).
    """

    def __init__(self, loader: Callable[[int], FrameCloud | None], capacity: int = 40):
        self.loader = loader
        self.capacity = max(1, int(capacity))
        self._d: OrderedDict[int, FrameCloud | None] = OrderedDict()
        self.lift_s = 0.0
        self.lifted = 0

    def get(self, index: int) -> FrameCloud | None:
        if index in self._d:
            self._d.move_to_end(index)
            return self._d[index]
        t = time.perf_counter()
        cloud = self.loader(index)
        self.lift_s += time.perf_counter() - t
        self.lifted += 1
        self._d[index] = cloud
        while len(self._d) > self.capacity:
            self._d.popitem(last=False)
        return cloud

    @property
    def nbytes(self) -> int:
        return sum(c.nbytes for c in self._d.values() if c is not None)


def _dynamic_layer(points: np.ndarray, ids: np.ndarray, cells: np.ndarray, on_surface: np.ndarray | None,
                   grid: GridSpec, cfg: PseudolabelConfig, camera_xz: tuple[float, float],
                   stats: dict) -> tuple[np.ndarray, list[Box]]:
    """Steps 5-6: (Z, X) uint8 layer of the dynamic classes (255 elsewhere) and the boxes painted.

    Args:
        points, ids, cells: the consistent dynamic points (grid frame), their BEV ids and :func:`cell_index`.
        on_surface: (N,) bool, points confirmed by the t0 depth (None without the free-space check); a cluster
            then needs ``cfg.min_surface_points`` of them (else t0 never saw that object).
    """
    layer = np.full(grid.bev_shape_zx, IGNORE_ID, dtype=np.uint8)
    boxes: list[Box] = []
    rng = np.random.default_rng(cfg.ransac_seed)
    k, it = cfg.closing_kernel_cells, cfg.closing_iterations
    for name in DYNAMIC_PAINT_ORDER:
        cid = bev_id(name)
        sel = np.flatnonzero((ids == cid) & (cells >= 0))
        if len(sel) == 0:
            continue
        pts = points[sel]
        if cfg.dynamic_mode == "points":
            paint_point_cells(layer, pts, cid, grid, k, it)
            continue
        pc = cfg.dynamic.for_bev_id(cid)
        voxel = cfg.cluster_voxel_m
        while len(pts) > cfg.max_cluster_points:  # bound DBSCAN's cost (noisy depth spreads objects out)
            voxel *= 1.5
            rep, surf_rep = voxel_representatives(pts, voxel, None, None if on_surface is None else on_surface[sel])
            sel, pts = sel[rep], pts[rep]
            if on_surface is not None:
                on_surface = on_surface.copy()
                on_surface[sel] = surf_rep
            stats[f"cluster_voxel_{name}"] = round(voxel, 3)
        clusters = cluster_points(pts, eps_m=pc.eps_m, min_samples=pc.min_samples, min_cluster_points=pc.min_cluster_points,
                                  voxel_m=None, in_3d=cfg.cluster_in_3d)
        if on_surface is not None:
            surf = on_surface[sel]
            clusters = [c for c in clusters if int(surf[c].sum()) >= cfg.min_surface_points]
        stats[f"clusters_{name}"] = len(clusters)
        class_boxes = []
        for ci in clusters:
            c = pts[ci]
            if cfg.dynamic_mode == "cluster":
                paint_point_cells(layer, c, cid, grid, k, it)
                continue
            xz = c[:, [0, 2]].astype(np.float64)
            # RANSAC on one point per ground-plane cell of the cluster voxel: uniform density, bounded cost
            first, _ = voxel_representatives(xz, cfg.cluster_voxel_m)
            e = fit_ellipse_ransac(xz[first], iterations=cfg.ransac_iterations, inlier_m=cfg.ransac_inlier_m,
                                   min_points=cfg.ransac_min_points, max_semi_axis=pc.length_m[1], rng=rng)
            class_boxes.append(box_from_cluster(xz, e, cid, pc.length_m, pc.width_m, camera_xz=camera_xz,
                                                grow_away=cfg.grow_away_from_camera, percentile=cfg.box_percentile))
        rasterise_boxes(class_boxes, grid, layer)
        boxes.extend(class_boxes)
    return layer, boxes


def pseudolabel_window(
    fv_labels0: np.ndarray,
    K: np.ndarray,
    grid: GridSpec,
    cfg: PseudolabelConfig,
    clouds: list[FrameCloud],
    T_cam0_list: list[np.ndarray],
    *,
    depth0_m: np.ndarray | None = None,
    T_grid_cam: np.ndarray | None = None,
    fov_mask_zx: np.ndarray | None = None,
    source_offsets: list[int] | None = None,
) -> WindowResult:
    """Steps 2-7 for target frame t0.

    Args:
        fv_labels0: (H, W) uint8 FV label of t0 (255 = unlabelled); its size is the image size of ``K``.
        K: (3, 3) intrinsics.
        grid: output grid (BEV shape ``grid.bev_shape_zx``).
        cfg: parameters (``accumulate``/``dynamic_mode`` select the Table 3 ablations; the caller passes only the
            t0 cloud when ``accumulate`` is False).
        clouds: lifted source frames (:func:`lift_frame`), each in its own camera frame.
        T_cam0_list: (4, 4) ``T_cam0_cami`` per cloud.
        depth0_m: (H, W) t0 depth, for the depth checks of the dynamic filter (``cfg.free_space_check``,
            ``cfg.depth_consistency_rel``); None skips them.
        T_grid_cam: (4, 4) t0 camera -> grid frame (None = identity: grid axes = camera axes).
        fov_mask_zx: (Z, X) bool cells to keep; None = ``bev_fov_mask`` when ``cfg.fov_mask``.
        source_offsets: position of each cloud relative to t0 in the window (t0 = 0, the next labelled frame = 1);
            dynamic points come only from clouds within ``cfg.dynamic_window``. None = every cloud counts as 0.
    """
    t_start = time.perf_counter()
    stats: dict = {}
    T_gc = np.eye(4) if T_grid_cam is None else np.asarray(T_grid_cam, dtype=np.float64)
    # one pass: every cloud straight into the grid frame
    cloud = accumulate(clouds, [T_gc @ np.asarray(T, dtype=np.float64) for T in T_cam0_list])
    stats["points_accumulated"] = len(cloud)
    stats["cloud_bytes"] = cloud.nbytes
    pts, ids = cloud.points, cloud.bev_ids
    camera_xz = (float(T_gc[0, 3]), float(T_gc[2, 3]))
    t1 = time.perf_counter()
    dyn = np.flatnonzero(np.isin(ids, np.asarray(BEV_DYNAMIC, dtype=ids.dtype)))
    if source_offsets is not None and len(dyn):
        if len(source_offsets) != len(clouds):
            raise ValueError(f"pseudolabel_window: {len(source_offsets)} source offsets for {len(clouds)} clouds")
        off = np.asarray(source_offsets)
        use = (off >= -cfg.dynamic_window[0]) & (off <= cfg.dynamic_window[1])
        cloud_of = np.searchsorted(np.cumsum([len(c) for c in clouds]), dyn, side="right")
        dyn = dyn[use[cloud_of]]
    d_pts, d_ids = pts[dyn], ids[dyn]
    d_surf = None
    if cfg.dynamic_consistency and len(dyn):
        T_cg = inv_T(T_gc)
        p_cam0 = d_pts @ np.ascontiguousarray(T_cg[:3, :3].T, dtype=np.float32) + T_cg[:3, 3].astype(np.float32)
        has_d0 = depth0_m is not None
        fs = (cfg.free_space_margin_m, cfg.free_space_margin_rel) if cfg.free_space_check and has_d0 else None
        behind = {c: cfg.dynamic.for_bev_id(c).length_m[1] for c in BEV_DYNAMIC}
        ok, surf = dynamic_consistency_mask(p_cam0, d_ids, fv_labels0, K, depth0_m=depth0_m,
                                            depth_rel=cfg.depth_consistency_rel if has_d0 else None, free_space=fs,
                                            behind_m=behind, return_on_surface=True)
        stats["dynamic_points_rejected"] = int((~ok).sum())
        d_pts, d_ids = d_pts[ok], d_ids[ok]
        d_surf = surf[ok] if fs is not None else None
    if len(d_pts) and cfg.cluster_voxel_m:
        # one point per cluster voxel and class bounds every later dynamic step
        rep, d_surf = voxel_representatives(d_pts, cfg.cluster_voxel_m, d_ids, d_surf)
        d_pts, d_ids = d_pts[rep], d_ids[rep]
    stats["dynamic_points"] = len(d_pts)
    t2 = time.perf_counter()
    cells = cell_index(pts, grid)
    votes = vote_counts(pts, ids, grid, BEV_STATIC, cells=cells)
    static = majority_labels(votes, BEV_STATIC, cfg.static_priority_ids, cfg.min_votes)
    stats["static_cells_observed"] = int((static != IGNORE_ID).sum())
    static = close_fill(static, cfg.static_priority_ids, cfg.closing_kernel_cells, cfg.closing_iterations)
    t3 = time.perf_counter()
    d_cells = cell_index(d_pts, grid)
    dynamic, boxes = _dynamic_layer(d_pts, d_ids, d_cells, d_surf, grid, cfg, camera_xz, stats)
    t4 = time.perf_counter()
    if fov_mask_zx is None and cfg.fov_mask:
        h, w = fv_labels0.shape
        fov_mask_zx = bev_fov_mask(grid, K, (w, h))
    out = merge_layers(static, dynamic, fov_mask_zx)
    t5 = time.perf_counter()
    stats["boxes"] = len(boxes)
    stats["seconds"] = {"accumulate": t1 - t_start, "dynamic_filter": t2 - t1, "static": t3 - t2,
                        "instances_boxes": t4 - t3, "merge": t5 - t4, "window": t5 - t_start}
    return WindowResult(out, tuple(boxes), stats)

