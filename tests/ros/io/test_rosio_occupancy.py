"""BEV tensor <-> nav_msgs/OccupancyGrid (DESIGN.md section 4 encoding, origin pose)."""

import numpy as np
import pytest

from skyeye_core.errors import InputError
from skyeye_core.geometry import LITE_GRID, R_BASE_CAM_OPTICAL, T_cam_occgrid, make_T, quat_to_R, transform_points
from skyeye_ros import convert as C
from skyeye_ros.bag import messages as M
from skyeye_ros.bag import typestore

GRID = LITE_GRID
CAM_H = 1.55
IZ, IX, CLASS = 300, 20, 6  # far forward, near the left edge, "car"


def _pattern():
    bev = np.full(GRID.bev_shape_zx, 255, np.uint8)
    bev[IZ, IX] = CLASS
    return bev


def _cell_centre_in_frame(fields, row, col):
    res = fields["resolution"]
    T = make_T(quat_to_R(fields["origin_quat_xyzw"]), fields["origin_xyz"])
    return transform_points(T, [[(col + 0.5) * res, (row + 0.5) * res, 0.0]])[0]


def test_marked_cell_lands_at_expected_row_col_and_place_in_optical_frame():
    f = C.bev_to_occupancy_fields(_pattern(), GRID, camera_height_m=CAM_H)
    nz, nx = GRID.bev_shape_zx
    assert (f["width"], f["height"]) == (nz, nx)  # columns forward, rows lateral
    assert f["resolution"] == pytest.approx(GRID.bev_cell_m)
    occ = np.frombuffer(f["data"], np.int8).reshape(f["height"], f["width"])
    row, col = nx - 1 - IX, IZ  # cell (0, 0) is near-right, rows run to the left
    assert occ[row, col] == CLASS
    assert (occ == -1).sum() == occ.size - 1  # 255 unknown -> -1
    x, y, z = _cell_centre_in_frame(f, row, col)
    c = GRID.bev_cell_m
    assert x == pytest.approx(GRID.x_min_m + (IX + 0.5) * c)  # left of the camera: x < 0
    assert x < -20.0 and z > 40.0
    assert z == pytest.approx(GRID.z_min_m + (IZ + 0.5) * c)
    assert y == pytest.approx(CAM_H)  # on the ground, camera height below the optical centre


def test_origin_pose_equals_T_cam_occgrid():
    f = C.bev_to_occupancy_fields(_pattern(), GRID, camera_height_m=CAM_H)
    T = T_cam_occgrid(GRID, CAM_H)
    np.testing.assert_allclose(f["origin_xyz"], T[:3, 3])
    np.testing.assert_allclose(quat_to_R(f["origin_quat_xyzw"]), T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(f["origin_xyz"], [GRID.x_max_m, CAM_H, GRID.z_min_m])


def test_base_link_publication_is_level_and_forward_left():
    T_base_cam = make_T(R_BASE_CAM_OPTICAL, [1.2, 0.0, CAM_H + 0.3])  # camera 1.2 m ahead, base 0.3 m above ground
    f = C.bev_to_occupancy_fields(_pattern(), GRID, T_frame_cam=T_base_cam, camera_height_m=CAM_H)
    np.testing.assert_allclose(f["origin_quat_xyzw"], [0, 0, 0, 1], atol=1e-12)  # grid axes = base axes
    np.testing.assert_allclose(f["origin_xyz"], [1.2 + GRID.z_min_m, -GRID.x_max_m, 0.3], atol=1e-12)
    nx = GRID.bev_shape_zx[1]
    x, y, z = _cell_centre_in_frame(f, nx - 1 - IX, IZ)
    c = GRID.bev_cell_m
    assert x == pytest.approx(1.2 + (IZ + 0.5) * c)  # forward
    assert y == pytest.approx(-(GRID.x_min_m + (IX + 0.5) * c))  # left is +y
    assert y > 20.0
    assert z == pytest.approx(0.3)


def test_round_trip_through_message_and_back():
    bev = _pattern()
    bev[0, 0] = 1  # nearest-left corner too
    f = C.bev_to_occupancy_fields(bev, GRID, camera_height_m=CAM_H)
    ts = typestore()
    msg = M.occupancy_grid_msg(f, 123_000_000_456, "camera_optical_frame")
    msg = ts.deserialize_cdr(ts.serialize_cdr(msg, M.MSGTYPE_OCCUPANCY_GRID), M.MSGTYPE_OCCUPANCY_GRID)
    assert C.stamp_to_ns(msg.info.map_load_time) == 123_000_000_456
    back, info = C.occupancy_to_bev(msg)
    assert back.dtype == np.int8 and back.shape == GRID.bev_shape_zx
    np.testing.assert_array_equal(back.view(np.uint8), bev)
    assert back[IZ, IX] == CLASS and back[0, 0] == 1
    np.testing.assert_allclose(info["T_frame_occgrid"], T_cam_occgrid(GRID, CAM_H), atol=1e-12)
    assert info["frame_id"] == "camera_optical_frame" and info["stamp_ns"] == 123_000_000_456


def test_cost_grid_int8_values_pass_through():
    cost = np.full(GRID.bev_shape_zx, -1, np.int8)
    cost[5, 6] = 100
    f = C.bev_to_occupancy_fields(cost, GRID, camera_height_m=CAM_H)
    back, _ = C.occupancy_to_bev(M.occupancy_grid_msg(f, 0, "base_link"))
    np.testing.assert_array_equal(back, cost)


def test_bad_occupancy_inputs_are_rejected():
    with pytest.raises(InputError, match=r"BEV array has shape \(10, 10\); expected the grid's"):
        C.bev_to_occupancy_fields(np.zeros((10, 10), np.uint8), GRID, camera_height_m=CAM_H)
    bad = _pattern()
    bad[1, 1] = 200
    with pytest.raises(InputError, match="BEV values must be 0..127 or 255"):
        C.bev_to_occupancy_fields(bad, GRID, camera_height_m=CAM_H)
    with pytest.raises(InputError, match="camera_height_m is required"):
        C.bev_to_occupancy_fields(_pattern(), GRID)
    msg = M.occupancy_grid_msg(C.bev_to_occupancy_fields(_pattern(), GRID, camera_height_m=CAM_H), 0, "cam")
    msg.info.width -= 1
    with pytest.raises(InputError, match=r"OccupancyGrid\.data has \d+ cells; expected info\.width\*info\.height"):
        C.occupancy_to_bev(msg)
