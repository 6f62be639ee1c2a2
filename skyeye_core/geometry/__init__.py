"""Frames, SE(3), the pinhole camera, the GridSpec and the three BEV views.

This package is the one owner of every transform and grid number (DESIGN.md section 4).
"""

from .bev_views import (
    R_CAM_OCCGRID,
    T_cam_occgrid,
    occgrid_origin_quat_xyzw,
    occupancy_to_tensor,
    picture_to_tensor,
    tensor_to_occupancy,
    tensor_to_picture,
)
from .camera import check_K, make_K, project, resize_intrinsics, scale_intrinsics, unproject, unproject_depth_map
from .frames import (
    R_BASE_CAM_OPTICAL,
    T_cam0_cami,
    T_cam_from_base_pose,
    levelled_T_grid_cam,
    levelled_T_odom_cam,
    relative_T_cami_cam0,
)
from .grid import LITE_GRID, NAMED_GRIDS, PAPER_GRID, GridSpec, bev_fov_mask
from .levelling import (
    R_cam_grid_of_mount,
    T_cam_grid_of,
    level_image,
    levelling_angles_deg,
    levelling_homography,
    levelling_rotation,
    needs_levelling,
)
from .se3 import (
    R_to_quat,
    R_to_rpy,
    interpolate_T,
    inv_T,
    is_rigid,
    make_T,
    quat_to_R,
    rpy_to_R,
    slerp,
    transform_points,
)

__all__ = [
    "R_CAM_OCCGRID", "T_cam_occgrid", "occgrid_origin_quat_xyzw", "occupancy_to_tensor", "picture_to_tensor",
    "tensor_to_occupancy", "tensor_to_picture",
    "check_K", "make_K", "project", "resize_intrinsics", "scale_intrinsics", "unproject", "unproject_depth_map",
    "R_BASE_CAM_OPTICAL", "T_cam_from_base_pose", "relative_T_cami_cam0", "T_cam0_cami", "levelled_T_odom_cam",
    "levelled_T_grid_cam",
    "R_cam_grid_of_mount", "T_cam_grid_of", "level_image", "levelling_angles_deg", "levelling_homography",
    "levelling_rotation", "needs_levelling",
    "LITE_GRID", "PAPER_GRID", "NAMED_GRIDS", "GridSpec", "bev_fov_mask",
    "R_to_quat", "R_to_rpy", "interpolate_T", "inv_T", "is_rigid", "make_T", "quat_to_R", "rpy_to_R", "slerp",
    "transform_points",
]
