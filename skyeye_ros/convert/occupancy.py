"""BEV tensor view <-> ``nav_msgs/OccupancyGrid`` (DESIGN.md section 4 encoding, origin pose)."""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import R_to_quat, T_cam_occgrid, occupancy_to_tensor, tensor_to_occupancy
from skyeye_core.geometry.grid import GridSpec

from ._fields import _assign_bytes, _bytes_view
from .poses import pose_to_T, stamp_to_ns

__all__ = ["bev_to_occupancy_fields", "occupancy_to_bev", "fill_occupancy_msg"]


def _to_int8(bev: np.ndarray) -> np.ndarray:
    a = np.asarray(bev)
    if a.dtype == np.int8:
        return a
    if a.dtype == np.uint8:
        bad = (a > 127) & (a != 255)
        if bad.any():
            raise InputError(f"BEV values must be 0..127 or 255 (unknown); found {int(a[bad][0])}")
        return a.view(np.int8)
    if a.dtype.kind not in "iu":
        raise InputError(f"BEV array has dtype {a.dtype}; expected integer class ids")
    if a.size and (a.min() < -1 or a.max() > 127):
        raise InputError(f"BEV values must lie in -1..127 (-1 unknown); found {int(a.min())}..{int(a.max())}")
    return a.astype(np.int8)


def bev_to_occupancy_fields(bev_zx: np.ndarray, grid: GridSpec, T_frame_cam: np.ndarray | None = None,
                            camera_height_m: float | None = None) -> dict:
    """OccupancyGrid fields for a BEV map in the tensor view (DESIGN.md section 4).

    Args:
        bev_zx: ``(Z, X)`` tensor view (z = 0 nearest, x = 0 left), class ids or 0..100 costs;
            int8 with -1 unknown, or uint8 with 255 unknown (becomes -1).
        grid: the GridSpec whose ``bev_shape_zx`` the map has.
        T_frame_cam: (4, 4) pose of the camera (the grid's camera-axes frame) in the frame the grid
            is published in; identity (None) publishes in the optical frame, ``T_base_cam`` in base_link.
        camera_height_m: height of the camera above the ground plane, metres (required).
    Returns:
        ``dict(resolution, width (= Z), height (= X), origin_xyz (3,), origin_quat_xyzw (4,),
        T_frame_occgrid (4, 4), data: bytes)``: cell (0, 0) is the near-right corner on the ground.
    """
    if camera_height_m is None:
        raise InputError("bev_to_occupancy_fields: camera_height_m is required (camera height above the ground, m)")
    a = np.asarray(bev_zx)
    if a.shape != grid.bev_shape_zx:
        raise InputError(f"BEV array has shape {a.shape}; expected the grid's (Z, X) = {grid.bev_shape_zx}")
    occ = tensor_to_occupancy(_to_int8(a))  # (rows = X, cols = Z)
    T = T_cam_occgrid(grid, float(camera_height_m))
    if T_frame_cam is not None:
        T = np.asarray(T_frame_cam, dtype=np.float64) @ T
    return {
        "resolution": float(grid.bev_cell_m),
        "width": int(occ.shape[1]),
        "height": int(occ.shape[0]),
        "origin_xyz": T[:3, 3].copy(),
        "origin_quat_xyzw": R_to_quat(T[:3, :3]),
        "T_frame_occgrid": T,
        "data": occ.tobytes(),
    }


def occupancy_to_bev(msg) -> tuple[np.ndarray, dict]:
    """BEV tensor view of a ``nav_msgs/OccupancyGrid``.

    Returns:
        ``(bev_zx int8 (Z = info.width, X = info.height), info)`` with -1 unknown, and
        ``info = dict(resolution, width, height, origin_xyz, origin_quat_xyzw, T_frame_occgrid,
        frame_id, stamp_ns)``.
    """
    inf = msg.info
    w, h = int(inf.width), int(inf.height)
    data = _bytes_view(msg.data, np.int8)
    if data.size != w * h:
        raise InputError(
            f"OccupancyGrid.data has {data.size} cells; expected info.width*info.height = {w}*{h} = {w * h}"
        )
    bev = occupancy_to_tensor(data.reshape(h, w))
    T = pose_to_T(inf.origin)
    info = {
        "resolution": float(inf.resolution),
        "width": w,
        "height": h,
        "origin_xyz": T[:3, 3].copy(),
        "origin_quat_xyzw": R_to_quat(T[:3, :3]),
        "T_frame_occgrid": T,
        "frame_id": str(msg.header.frame_id),
        "stamp_ns": stamp_to_ns(msg.header.stamp),
    }
    return bev, info


def fill_occupancy_msg(msg, fields: dict):
    """Copy :func:`bev_to_occupancy_fields` output into an OccupancyGrid (rclpy or rosbags); returns msg.

    Header and ``info.map_load_time`` are left to the caller (use the input image stamp).
    """
    inf = msg.info
    inf.resolution = float(fields["resolution"])
    inf.width = int(fields["width"])
    inf.height = int(fields["height"])
    p, q = inf.origin.position, inf.origin.orientation
    p.x, p.y, p.z = (float(v) for v in fields["origin_xyz"])
    q.x, q.y, q.z, q.w = (float(v) for v in fields["origin_quat_xyzw"])
    _assign_bytes(msg, "data", fields["data"], np.int8)
    return msg
