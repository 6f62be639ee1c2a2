"""Known-answer tests of the renderer on hand-made flat worlds (skyeye_core.sim.scenes)."""

import numpy as np
import pytest

from skyeye_core.classes import FV_SKY, bev_id, fv_id
from skyeye_core.geometry import (
    PAPER_GRID,
    R_BASE_CAM_OPTICAL,
    inv_T,
    make_T,
    project,
    relative_T_cami_cam0,
    transform_points,
)
from skyeye_core.sim import camera_K, render_frame, simulate_drive
from skyeye_core.sim.scenes import box_prim, flat_world, parked_car

WH = (352, 96)
H_CAM = 1.55


def level_camera(x=0.0, y=0.0, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return make_T(Rz @ R_BASE_CAM_OPTICAL, [x, y, H_CAM])


@pytest.fixture(scope="module")
def scene():
    car, car_fp = parked_car((14.0, -1.0), np.deg2rad(30.0))
    house = box_prim((30.0, 12.0), (5.0, 3.0, 6.0))
    world = flat_world([car, house], [car_fp], sidewalk_from_y_m=6.0)
    K = camera_K(WH)
    frame = render_frame(world, level_camera(), K, WH, 0.0)
    return world, K, frame, car, car_fp


def test_road_and_sidewalk_depth_follow_the_plane_equation(scene):
    world, K, fr, *_ = scene
    v = np.arange(WH[1])
    below = v > K[1, 2] + 2
    for row in np.flatnonzero(below):
        lab = fr.fv_labels[row]
        road = lab == fv_id("road")
        side = lab == fv_id("sidewalk")
        expect_road = H_CAM * K[1, 1] / (row - K[1, 2])
        expect_side = (H_CAM - world.ground.curb_height_m) * K[1, 1] / (row - K[1, 2])
        if road.any():
            np.testing.assert_allclose(fr.depth_m[row, road], expect_road, rtol=1e-5)
        top = side & np.isclose(fr.depth_m[row], expect_side, rtol=1e-5)
        face = side & ~top  # curb face pixels: between the two planes
        assert np.all(fr.depth_m[row, face] <= expect_road * (1 + 1e-5) + 1e-6)
        assert np.all(fr.depth_m[row, face] >= expect_side * (1 - 1e-5) - 1e-6)
    assert (fr.fv_labels == fv_id("road")).sum() > 1000 and (fr.fv_labels == fv_id("sidewalk")).sum() > 200


def test_sky_has_no_depth_and_labelled_pixels_have_depth(scene):
    _, _, fr, *_ = scene
    sky = fr.fv_labels == FV_SKY
    assert sky.sum() > 1000
    assert np.all(fr.depth_m[sky] == 0)
    other = ~sky & (fr.fv_labels != 255)
    assert np.all(fr.depth_m[other] > 0)


def test_box_face_depth_and_projection(scene):
    world, K, fr, *_ = scene
    # House front face x = 25 (perpendicular to the optical axis): z-depth 25 m everywhere on it.
    # Optical x = -world y, y = 1.55 - world z: the face spans world y in [9, 15], z in [0, 12].
    uv, _ = project(K, np.array([[-(12.0 - 3.0), H_CAM - 6.0, 25.0], [-(12.0 + 3.0), H_CAM - 0.5, 25.0]]))
    u_lo, u_hi = int(np.ceil(uv[1, 0])), int(np.floor(uv[0, 0]))
    v_lo, v_hi = int(np.ceil(uv[0, 1])), int(np.floor(uv[1, 1]))
    patch_lab = fr.fv_labels[v_lo:v_hi + 1, u_lo:u_hi + 1]
    patch_depth = fr.depth_m[v_lo:v_hi + 1, u_lo:u_hi + 1]
    assert np.all(patch_lab == fv_id("building"))
    np.testing.assert_allclose(patch_depth, 25.0, rtol=1e-5)
    # One pixel outside the left silhouette is no longer building.
    assert np.all(fr.fv_labels[v_lo:v_hi + 1, u_lo - 2] != fv_id("building"))


def test_car_footprint_matches_its_box_within_one_cell(scene):
    world, K, fr, car, fp = scene
    xs, zs = PAPER_GRID.bev_centres_m()
    X, Z = np.meshgrid(xs, zs)  # optical x (right) = -world y, z = world x (camera at the origin)
    wx, wy = Z, -X
    c, s = np.cos(fp.yaw[0]), np.sin(fp.yaw[0])
    along = (wx - fp.center[0, 0]) * c + (wy - fp.center[0, 1]) * s
    across = -(wx - fp.center[0, 0]) * s + (wy - fp.center[0, 1]) * c
    body = car.half[0]  # the car body box = footprint
    assert np.isclose(body[0], fp.half_len[0]) and np.isclose(body[1], fp.half_wid[0])
    cell = PAPER_GRID.bev_cell_m
    inner = (np.abs(along) <= body[0] - cell) & (np.abs(across) <= body[1] - cell)
    outer = (np.abs(along) <= body[0] + cell) & (np.abs(across) <= body[1] + cell)
    car_cells = fr.bev_gt == bev_id("car")
    assert car_cells.sum() > 0.8 * (4 * body[0] * body[1]) / cell**2
    assert np.all(car_cells[inner]) and not np.any(car_cells & ~outer)


def test_bev_ground_and_fov(scene):
    world, K, fr, *_ = scene
    iz, ix, _ = PAPER_GRID.bev_cell_of(np.array([0.0, -10.0, 20.0]), np.array([10.0, 20.0, 5.0]))
    assert fr.bev_gt[iz[0], ix[0]] == bev_id("road")  # straight ahead, on the road
    assert fr.bev_gt[iz[1], ix[1]] == bev_id("sidewalk")  # 10 m left (world y = 10 >= 6)
    assert fr.bev_gt[iz[2], ix[2]] == 255  # 20 m right at 5 m ahead: outside the horizontal FOV
    # The house footprint is *not* in the raster of a flat test world: BEV buildings come from the raster.
    assert fr.bev_gt.shape == PAPER_GRID.bev_shape_zx


def test_static_point_reprojects_through_T_cami_cam0_below_one_pixel():
    house = box_prim((40.0, 9.0), (5.0, 3.0, 6.0))  # front face x = 35, y in [6, 12]
    world = flat_world([house], sidewalk_from_y_m=None, turn_radius_m=300.0, speed_mps=9.0)
    drive = simulate_drive(0, 25, WH, world=world)
    K = drive.K
    T0 = drive.T_odom_cam(0)
    f0 = drive.render(0)
    X = np.array([[35.0, 12.0, 3.0]])  # left silhouette corner of the front face at 3 m height
    uv0, _ = project(K, transform_points(inv_T(T0), X))
    u0, v0 = uv0[0]
    col_in = int(np.ceil(u0)) + 1
    d0 = f0.depth_m[int(round(v0)), col_in]
    ray = np.linalg.inv(K) @ np.array([u0, v0, 1.0])
    P0 = ray * d0  # rendered depth of the face at the corner's exact pixel
    for i in (10, 24):
        Ti = drive.T_odom_cam(i)
        uvi, _ = project(K, transform_points(relative_T_cami_cam0(T0, Ti), P0[None]))
        ui, vi = uvi[0]
        row = drive.render(i).fv_labels[int(round(vi))]
        cols = np.flatnonzero(row == fv_id("building"))
        measured = cols.min() - 0.5  # silhouette lies between the last non-building and first building pixel
        assert abs(ui - measured) < 1.0, (i, ui, measured)
        assert abs(ui - u0) > 5  # the camera really moved
