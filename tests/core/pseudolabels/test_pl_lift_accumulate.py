"""Lifting, ground filter, voxel downsampling, accumulation and IPM: known-answer tests."""

import numpy as np
import pytest

from skyeye_core.classes import BEV_STATIC, bev_id, fv_id
from skyeye_core.geometry import PAPER_GRID, make_K, make_T, rpy_to_R
from skyeye_core.pseudolabels.accumulate import FrameCloud, T_cam0_cami, accumulate, frame_cloud, voxel_downsample
from skyeye_core.pseudolabels.densify import vote_counts
from skyeye_core.pseudolabels.ipm import ipm_depth_map
from skyeye_core.pseudolabels.lift import ground_filter_mask, lift_labels

K = make_K(100.0, 100.0, 50.0, 25.0)  # image 100 x 50


def one_pixel(u, v, depth, fv):
    lab = np.full((50, 100), 255, np.uint8)
    d = np.zeros((50, 100), np.float32)
    lab[v, u] = fv
    d[v, u] = depth
    return lab, d


def test_lifted_pixel_with_known_depth_lands_in_expected_bev_cell():
    lab, d = one_pixel(60, 35, 10.0, fv_id("road"))
    pts, ids = lift_labels(lab, d, K)
    # (u - cx) / fx * z = 1 m right, (v - cy) / fy * z = 1 m down, 10 m ahead
    assert pts.tolist() == [[pytest.approx(1.0), pytest.approx(1.0), pytest.approx(10.0)]]
    assert ids.tolist() == [bev_id("road")]
    votes = vote_counts(pts, ids, PAPER_GRID, BEV_STATIC)
    # x = 1 m is 29.571 m from the left edge: column floor(29.571 / 0.074405) = 397; z = 10 m: row 134
    assert votes.sum() == 1 and votes[BEV_STATIC.index(bev_id("road")), 134, 397] == 1


def test_sky_vegetation_unlabelled_and_far_pixels_are_dropped():
    lab = np.full((50, 100), fv_id("car"), np.uint8)
    lab[0, :] = fv_id("sky")
    lab[1, :] = fv_id("vegetation")
    lab[2, :] = 255
    d = np.full((50, 100), 10.0, np.float32)
    d[3, :] = 45.0  # beyond the per-source max depth
    d[4, :] = 0.0  # no depth
    pts, ids = lift_labels(lab, d, K, max_depth_m=40.0)
    assert len(pts) == 45 * 100 and set(ids.tolist()) == {bev_id("car")}
    pts2, _ = lift_labels(lab, d, K, pixel_stride=2)
    assert len(pts2) == 22 * 50  # rows 0, 2, 4 dropped of 25 strided rows; 50 strided columns


def test_ground_filter_drops_flat_points_off_the_local_ground():
    rng = np.random.default_rng(0)
    ground = np.c_[rng.uniform(-5, 5, 500), np.full(500, 1.55), rng.uniform(5, 15, 500)]
    stray = np.array([[0.5, -0.5, 10.0], [1.0, 1.0, 8.0], [2.0, 1.55 + 0.3, 6.0]])  # 2.05 m up, 0.55 m up, 0.3 m down
    wall = np.array([[0.5, -0.5, 10.0]])
    pts = np.r_[ground, stray, wall].astype(np.float32)
    ids = np.r_[np.full(503, bev_id("road")), [bev_id("building")]].astype(np.uint8)
    keep = ground_filter_mask(pts, ids, tolerance_m=0.5)
    assert keep[:500].all()
    assert keep[500:503].tolist() == [False, False, True]
    assert keep[503]  # buildings are not flat: always kept


def test_voxel_downsample_keeps_one_point_per_voxel_and_class():
    pts = np.array([[0.01, 0, 0], [0.02, 0, 0], [0.02, 0, 0], [0.3, 0, 0]], np.float32)
    ids = np.array([0, 0, 1, 0], np.uint8)
    p, i, c = voxel_downsample(pts, ids, 0.1)
    assert len(p) == 3
    assert sorted(zip(i.tolist(), c.tolist(), np.round(p[:, 0].astype(float), 2).tolist())) == [(0, 1, 0.3), (0, 2, 0.01), (1, 1, 0.02)]


def test_accumulate_carries_points_of_a_later_frame_into_t0():
    # frame i is 2 m ahead of t0 along the optical axis and yawed 90 deg (looking right)
    T_odom_cam0 = make_T(np.eye(3), [5.0, 0.0, 0.0])
    R = rpy_to_R(0.0, np.pi / 2, 0.0)  # rotation about optical y (down): camera z -> world x
    T_odom_cami = make_T(R, [5.0, 0.0, 2.0])
    c = FrameCloud(np.array([[0.0, 0.0, 3.0]], np.float32), np.array([2], np.uint8), np.array([1], np.int32))
    out = accumulate([c], [T_cam0_cami(T_odom_cam0, T_odom_cami)])
    # 3 m along frame i's optical axis = world +x 3 m from (5, 0, 2) -> t0 camera (3, 0, 2)
    assert out.points[0] == pytest.approx([3.0, 0.0, 2.0], abs=1e-5)
    assert out.bev_ids.tolist() == [2]


def test_frame_cloud_is_bounded_by_the_voxel_grid():
    lab = np.full((50, 100), fv_id("road"), np.uint8)
    # 5000 pixels of a wall at 4.9 m: x in [-2.45, 2.401], y in [-1.225, 1.176]. Not 5 m: there the
    # left column sits exactly on the voxel edge x = -2.5 and the last bit of K^-1 decides 10 or 11 voxels.
    d = np.full((50, 100), 4.9, np.float32)
    fc = frame_cloud(lab, d, K, voxel_m=0.5, ground_filter=False)
    assert len(fc) == 10 * 6 and fc.counts.sum() == 5000  # 10 x 6 voxels of 0.5 m


def test_ipm_depth_of_a_pixel_below_the_horizon():
    # camera 1.5 m above the ground looking along base +x, no pitch: T_base_cam = [R_base_cam_optical | (0, 0, 1.5)]
    from skyeye_core.geometry import R_BASE_CAM_OPTICAL

    T_base_cam = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5])
    d = ipm_depth_map(K, (100, 50), T_base_cam)
    # pixel row v = 35 looks 0.1 rad-ish down: ground at z = fy * h / (v - cy) = 100 * 1.5 / 10 = 15 m
    assert d[35, 50] == pytest.approx(15.0, rel=1e-5)
    assert d[25, 50] == 0.0 and d[10, 50] == 0.0  # horizon and sky: no depth
    d2 = ipm_depth_map(K, (100, 50), T_base_cam, camera_height_m=3.0, max_depth_m=20.0)
    assert d2[35, 50] == 0.0 and d2[45, 50] == pytest.approx(15.0, rel=1e-5)


def test_levelled_grid_of_a_pitched_camera_puts_the_ground_at_camera_height():
    from skyeye_core.geometry import R_BASE_CAM_OPTICAL, transform_points
    from skyeye_core.pseudolabels.accumulate import levelled_T_grid_cam

    T_odom_cam = make_T(rpy_to_R(0.0, np.deg2rad(10.0), np.deg2rad(30.0)) @ R_BASE_CAM_OPTICAL, [4.0, 2.0, 1.55])
    T_grid_cam = levelled_T_grid_cam(T_odom_cam)
    ground_odom = np.array([[4.0 + 10 * np.cos(np.pi / 6), 2.0 + 10 * np.sin(np.pi / 6), 0.0]])  # 10 m ahead
    p_cam = transform_points(np.linalg.inv(T_odom_cam), ground_odom)
    assert transform_points(T_grid_cam, p_cam)[0] == pytest.approx([0.0, 1.55, 10.0], abs=1e-9)


def test_ground_plane_fit_and_flat_pixels_moved_onto_it():
    from skyeye_core.pseudolabels.ground_plane import depth_on_ground_plane, fit_ground_plane

    rng = np.random.default_rng(5)
    x, z = rng.uniform(-5, 5, 2000), rng.uniform(2, 18, 2000)
    y = 1.5 + 0.02 * z + rng.normal(0, 0.3, 2000)  # noisy ground 1.5 m below, rising slightly
    y[:100] -= 3.0  # outliers (mislabelled points 3 m up)
    a, b, c = fit_ground_plane(np.c_[x, y, z])
    assert (a, b, c) == pytest.approx((0.0, 0.02, 1.5), abs=0.03)
    assert fit_ground_plane(np.c_[x, y - 1.4, z]) is None  # camera 0.1 m above its "ground": implausible
    # flat ground 1.5 m below the camera: pixel row 35 (10 px below cy, fy 100) meets it at 15 m
    lab = np.full((50, 100), fv_id("road"), np.uint8)
    lab[:26] = fv_id("sky")
    lab[40, 10:20] = fv_id("car")
    v = np.arange(50, dtype=np.float32)[:, None].repeat(100, 1)
    true = np.where(v > 25, 100 * 1.5 / np.maximum(v - 25, 1e-3), 0).astype(np.float32)
    noisy = true * rng.uniform(0.8, 1.2, true.shape).astype(np.float32)  # +-20 % depth noise
    out = depth_on_ground_plane(lab, noisy, K, range_m=20.0)
    assert out[35, 50] == pytest.approx(15.0, rel=0.05)
    road = (lab == fv_id("road")) & (true < 20)
    assert np.abs(out - true)[road].mean() < 0.3 * np.abs(noisy - true)[road].mean()  # far closer than the input
    assert out[40, 15] == noisy[40, 15]  # a car pixel keeps its depth


def test_building_extrusion_copies_lie_behind_the_facade_along_the_horizontal_ray():
    from skyeye_core.pseudolabels.accumulate import extrude_behind

    pts = np.array([[1.0, 1.0, 10.0], [1.0, 1.0, 10.0]], np.float32)
    ids = np.array([bev_id("building"), bev_id("road")], np.uint8)
    out, out_ids = extrude_behind(pts, ids, bev_id("building"), extrude_m=1.0, step_m=0.25)
    assert out.shape == (6, 3) and out_ids.tolist() == ids.tolist() + [bev_id("building")] * 4
    np.testing.assert_array_equal(out[:2], pts)  # the input first, unchanged; the road point is not copied
    u = np.array([1.0, 0.0, 10.0]) / np.sqrt(101.0)  # horizontal direction of the ray, height kept
    for k, p in enumerate(out[2:], start=1):
        np.testing.assert_allclose(p, pts[0] + 0.25 * k * u, atol=1e-5)
    same, same_ids = extrude_behind(pts, ids, bev_id("building"), extrude_m=0.0, step_m=0.25)
    assert same is pts and same_ids is ids


def test_frame_cloud_with_extrusion_votes_the_cells_behind_a_facade_pixel():
    lab, d = one_pixel(50, 35, 10.0, fv_id("building"))  # on the optical axis: x = 0, 1 m down, 10 m ahead
    plain = frame_cloud(lab, d, K, voxel_m=0.5, ground_filter=False, static_column_m=1000.0)
    grown = frame_cloud(lab, d, K, voxel_m=0.5, ground_filter=False, static_column_m=1000.0, building_extrude_m=2.0)
    assert len(plain) == 1 and plain.points[0, 2] == pytest.approx(10.0)
    # copies every 0.5 m (the voxel edge) up to 2 m behind: z = 10.5, 11, 11.5, 12, one column each
    assert sorted(np.round(grown.points[:, 2], 3).tolist()) == [10.0, 10.5, 11.0, 11.5, 12.0]
    assert np.all(grown.points[:, 0] == 0.0) and np.all(grown.bev_ids == bev_id("building"))
    assert grown.counts.tolist().count(1) == 5


def test_negative_building_extrusion_is_refused():
    from skyeye_core.pseudolabels.config import PseudolabelConfig

    with pytest.raises(ValueError, match="building_extrude_m"):
        PseudolabelConfig(building_extrude_m=-1.0)
