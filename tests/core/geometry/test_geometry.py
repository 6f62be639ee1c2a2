"""Known-answer tests for SE(3), the pinhole model, GridSpec and the three BEV views."""

import numpy as np
import pytest

from skyeye_core.geometry import (
    LITE_GRID,
    PAPER_GRID,
    R_BASE_CAM_OPTICAL,
    GridSpec,
    R_to_quat,
    T_cam_occgrid,
    bev_fov_mask,
    interpolate_T,
    inv_T,
    make_K,
    make_T,
    occupancy_to_tensor,
    picture_to_tensor,
    project,
    quat_to_R,
    relative_T_cami_cam0,
    resize_intrinsics,
    rpy_to_R,
    tensor_to_occupancy,
    tensor_to_picture,
    transform_points,
    unproject,
)

K_KITTI = make_K(552.554, 552.554, 682.049, 238.770)


def test_point_on_optical_axis_projects_to_principal_point():
    uv, z = project(K_KITTI, np.array([[0.0, 0.0, 10.0]]))
    assert uv[0] == pytest.approx([682.049, 238.770])
    assert z[0] == 10.0


def test_known_pixel():
    # 1 m right, 0.5 m down at 10 m: u = cx + fx*0.1, v = cy + fy*0.05
    uv, _ = project(K_KITTI, np.array([[1.0, 0.5, 10.0]]))
    assert uv[0] == pytest.approx([682.049 + 55.2554, 238.770 + 27.6277])


def test_project_unproject_identity():
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(-5, 5, 50), rng.uniform(-2, 2, 50), rng.uniform(1, 50, 50)]
    uv, z = project(K_KITTI, p)
    assert np.allclose(unproject(K_KITTI, uv, z), p)


def test_behind_camera_is_nan():
    uv, _ = project(K_KITTI, np.array([[0.0, 0.0, -1.0]]))
    assert np.all(np.isnan(uv))


def test_resize_intrinsics_keeps_pixel_centres():
    # Halving an image: pixel centre u maps to (u + 0.5)/2 - 0.5.
    K2 = resize_intrinsics(K_KITTI, (1408, 376), (704, 188))
    p = np.array([[2.0, 1.0, 12.0]])
    uv1, _ = project(K_KITTI, p)
    uv2, _ = project(K2, p)
    assert uv2[0] == pytest.approx((uv1[0] + 0.5) / 2 - 0.5)


def test_rigid_inverse():
    T = make_T(rpy_to_R(0.1, -0.2, 0.7), [1.0, -2.0, 3.0])
    assert np.allclose(T @ inv_T(T), np.eye(4))
    assert np.allclose(inv_T(T) @ T, np.eye(4))


def test_quaternion_round_trip_and_known_value():
    q = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])  # 90 deg yaw
    R = quat_to_R(q)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(R_to_quat(R), q)


def test_non_unit_quaternion_rejected():
    with pytest.raises(ValueError, match="norm"):
        quat_to_R([0, 0, 0, 2.0])


def test_interpolation_halfway():
    T0 = make_T(np.eye(3), [0, 0, 0])
    T1 = make_T(rpy_to_R(0, 0, np.pi / 2), [2.0, 4.0, 0])
    Th = interpolate_T(T0, T1, 0.5)
    assert np.allclose(Th[:3, 3], [1.0, 2.0, 0])
    assert np.allclose(Th[:3, :3], rpy_to_R(0, 0, np.pi / 4))


def test_camera_optical_axes_in_base():
    # optical z (forward) is base x, optical x (right) is base -y, optical y (down) is base -z
    assert np.allclose(R_BASE_CAM_OPTICAL @ [0, 0, 1], [1, 0, 0])
    assert np.allclose(R_BASE_CAM_OPTICAL @ [1, 0, 0], [0, -1, 0])
    assert np.allclose(R_BASE_CAM_OPTICAL @ [0, 1, 0], [0, 0, -1])


def test_relative_pose_moves_static_point():
    # Camera 0 at the origin, camera i 2 m forward (optical z): a point 10 m ahead is 8 m ahead of camera i.
    T_odom_cam0 = np.eye(4)
    T_odom_cami = make_T(np.eye(3), [0, 0, 2.0])
    p = transform_points(relative_T_cami_cam0(T_odom_cam0, T_odom_cami), [[0, 0, 10.0]])
    assert np.allclose(p, [[0, 0, 8.0]])


def test_paper_grid_numbers():
    g = PAPER_GRID
    assert g.voxel_shape_zyx == (88, 34, 96)
    assert g.bev_shape_zx == (704, 768)
    assert g.bev_cell_m == pytest.approx(0.074405, abs=1e-6)
    assert g.voxel_m == pytest.approx(0.595238, abs=1e-6)
    assert g.x_min_m == pytest.approx(-28.571, abs=1e-3) and g.x_max_m == pytest.approx(28.571, abs=1e-3)
    assert g.z_max_m == pytest.approx(52.381, abs=1e-3)
    assert g.y_min_m == -17.0


def test_lite_grid_is_exact_2x_coarsening():
    assert LITE_GRID.voxel_shape_zyx == (44, 17, 48)
    assert LITE_GRID.bev_shape_zx == (352, 384)
    assert LITE_GRID.bev_cell_m == pytest.approx(2 * PAPER_GRID.bev_cell_m)


def test_T_voxel_grid_maps_centres_to_integers():
    g = PAPER_GRID
    xs, ys, zs = g.voxel_centres_m()
    p = np.array([xs[5], ys[7], zs[11], 1.0])
    assert np.allclose(g.T_voxel_grid() @ p, [5, 7, 11, 1])
    # the camera (0, 0, 0) sits at x index 47.5 (between voxels 47 and 48), z index -0.5
    assert np.allclose(g.T_voxel_grid() @ [0, 0, 0, 1], [47.5, 17 / g.voxel_m - 0.5, -0.5, 1])


def test_bev_cell_of_known_point():
    g = PAPER_GRID
    # 10 m forward, 5 m to the left (x = -5): iz = floor(10/c), ix = floor((x - x_min)/c)
    iz, ix, inside = g.bev_cell_of(np.array([-5.0]), np.array([10.0]))
    c = g.bev_cell_m
    assert (iz[0], ix[0]) == (int(10 / c), int((-5 - g.x_min_m) / c))
    assert inside[0]
    assert ix[0] < g.bev_shape_zx[1] // 2  # left half


def test_gridspec_dict_round_trip_and_unknown_key():
    assert GridSpec.from_dict(PAPER_GRID.to_dict()) == PAPER_GRID
    with pytest.raises(ValueError, match="unknown"):
        GridSpec.from_dict({**PAPER_GRID.to_dict(), "bogus": 1})


def _marked_tensor():
    """One cell forward-left: z index 600 of 704 (far), x index 100 of 768 (left)."""
    t = np.zeros(PAPER_GRID.bev_shape_zx, dtype=np.int8)
    t[600, 100] = 7
    return t


def test_picture_view_forward_up_left_left():
    pic = tensor_to_picture(_marked_tensor())
    r, c = np.argwhere(pic == 7)[0]
    assert r < pic.shape[0] // 2  # forward = up
    assert c < pic.shape[1] // 2  # left = left
    assert (r, c) == (703 - 600, 100)
    assert np.array_equal(picture_to_tensor(pic), _marked_tensor())


def test_occupancy_view_forward_left():
    t = _marked_tensor()
    occ = tensor_to_occupancy(t)
    assert occ.shape == (768, 704)  # height = X (lateral), width = Z (forward)
    row, col = np.argwhere(occ == 7)[0]
    assert col == 600  # columns run forward
    assert row == 767 - 100  # rows run left: the left cell is at a high row index
    assert np.array_equal(occupancy_to_tensor(occ), t)
    # the cell's centre, through the origin pose, lands forward-left in the optical frame
    T = T_cam_occgrid(PAPER_GRID, 1.55)
    c = PAPER_GRID.bev_cell_m
    p_grid = np.array([(col + 0.5) * c, (row + 0.5) * c, 0.0])
    p_cam = transform_points(T, p_grid[None])[0]
    xs, zs = PAPER_GRID.bev_centres_m()
    assert np.allclose(p_cam, [xs[100], 1.55, zs[600]])


def test_fov_mask_known_cells():
    m = bev_fov_mask(PAPER_GRID, K_KITTI, (1408, 376))
    nz, nx = PAPER_GRID.bev_shape_zx
    assert m[nz - 1, nx // 2]  # straight ahead, far: visible
    assert not m[5, 0]  # near-left corner: outside the ~51 deg half-FOV
    # a cell at 45 deg left (x = -z) at 20 m is visible (half FOV ~51 deg)
    iz, ix, _ = PAPER_GRID.bev_cell_of(np.array([-19.0]), np.array([20.0]))
    assert m[iz[0], ix[0]]


def test_levelled_frame_of_a_pitched_camera():
    from skyeye_core.geometry import levelled_T_odom_cam

    # camera 1.55 m up looking along odom +x, pitched 10 deg down (rotation about the optical x axis)
    a = np.deg2rad(-10.0)  # about optical x: a negative angle turns the optical axis down (towards +y)
    R_pitch = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    R_odom_cam = R_BASE_CAM_OPTICAL @ R_pitch
    assert R_odom_cam[2, 2] < 0  # the optical axis points down a little
    T_odom_cam = make_T(R_odom_cam, [3.0, 4.0, 1.55])
    L = levelled_T_odom_cam(T_odom_cam)
    assert np.allclose(L[:3, 2], [1, 0, 0])  # z: forward on the ground
    assert np.allclose(L[:3, 1], [0, 0, -1])  # y: gravity
    assert np.allclose(L[:3, 0], [0, -1, 0])  # x: the vehicle's right
    assert np.allclose(L[:3, 3], [3.0, 4.0, 1.55])
    # a ground point 10 m ahead is 1.55 m below (y) and 10 m ahead (z) in the levelled frame
    p = transform_points(inv_T(L), [[13.0, 4.0, 0.0]])[0]
    assert np.allclose(p, [0.0, 1.55, 10.0])


def test_T_cam0_cami_carries_a_point_seen_from_camera_i_into_camera_0():
    from skyeye_core.geometry import T_cam0_cami

    # camera i is 2 m ahead of camera 0: a point 8 m ahead of camera i is 10 m ahead of camera 0
    T_odom_cam0, T_odom_cami = np.eye(4), make_T(np.eye(3), [0, 0, 2.0])
    assert np.allclose(transform_points(T_cam0_cami(T_odom_cam0, T_odom_cami), [[0, 0, 8.0]]), [[0, 0, 10.0]])
    assert np.allclose(T_cam0_cami(T_odom_cam0, T_odom_cami) @ relative_T_cami_cam0(T_odom_cam0, T_odom_cami),
                       np.eye(4))


def test_levelled_grid_of_a_camera_pitched_down_puts_a_ground_point_at_camera_height():
    from skyeye_core.geometry import levelled_T_grid_cam

    a = np.deg2rad(-10.0)  # pitched 10 deg down about optical x
    R_pitch = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    T_odom_cam = make_T(R_BASE_CAM_OPTICAL @ R_pitch, [3.0, 4.0, 1.55])
    T_grid_cam = levelled_T_grid_cam(T_odom_cam)
    assert np.allclose(T_grid_cam[:3, 3], 0.0)  # a rotation only
    ground_in_cam = transform_points(inv_T(T_odom_cam), [[13.0, 4.0, 0.0]])
    assert np.allclose(transform_points(T_grid_cam, ground_in_cam), [[0.0, 1.55, 10.0]])
