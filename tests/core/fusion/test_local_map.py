"""Known-answer tests of the rolling odom-frame BEV map (skyeye_core.fusion)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyeye_core.classes import BEV_CLASSES, bev_id
from skyeye_core.config import ConfigError
from skyeye_core.errors import InputError
from skyeye_core.fusion import FusionConfig, LocalMap, load_fusion_config
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, inv_T, make_T, rpy_to_R, transform_points

# BEV (Z, X) = (20, 12) cells of 0.25 m: x in [-1.5, 1.5) m, z in [1, 6) m (asymmetric on purpose).
GRID = GridSpec(x_min_m=-1.5, y_min_m=-2.0, z_min_m=1.0, voxel_m=0.5, num_x=6, num_y=5, num_z=10, bev_subdiv=2)
H_M = 1.5  # camera height
ROAD, CAR = bev_id("road"), bev_id("car")
CFG = FusionConfig(size_m=10.0, centre_ahead_m=3.0, decay_static=0.9, decay_dynamic=0.5)


def cam_pose(x: float, y: float, yaw: float) -> np.ndarray:
    """T_odom_cam of a level camera at (x, y, H_M) looking along odom yaw."""
    return make_T(rpy_to_R(0.0, 0.0, yaw) @ R_BASE_CAM_OPTICAL, [x, y, H_M])


def frame_with(cells: dict[tuple[int, int], int]) -> np.ndarray:
    cls = np.full(GRID.bev_shape_zx, 255, np.uint8)
    for zx, k in cells.items():
        cls[zx] = k
    return cls


def odom_point_of_cell(T_odom_cam: np.ndarray, iz: int, ix: int) -> np.ndarray:
    """Odom (x, y) of the centre of BEV cell (iz, ix) on the ground."""
    x, z = GRID.bev_centres_m()
    return transform_points(T_odom_cam, np.array([[x[ix], H_M, z[iz]]]))[0, :2]


def cell_seeing(T_odom_cam: np.ndarray, xy: np.ndarray) -> tuple[int, int]:
    """BEV cell (iz, ix) of a camera pose that contains odom ground point ``xy`` (via GridSpec.bev_cell_of)."""
    p = transform_points(inv_T(T_odom_cam), np.array([[xy[0], xy[1], 0.0]]))[0]
    iz, ix, inside = GRID.bev_cell_of(p[0], p[2])
    assert inside
    return int(iz), int(ix)


def test_unknown_until_observed():
    m = LocalMap(GRID, CFG)
    assert m.window.n == 40  # 10 m / 0.25 m
    v = m.view()
    assert (v.classes == 255).all() and v.observed_area_m2 == 0.0
    m.update(frame_with({}), None, cam_pose(0, 0, 0), H_M)
    assert m.view().observed_area_m2 == 0.0


def test_static_cell_from_two_poses_same_odom_cell_evidence_grows():
    m = LocalMap(GRID, CFG)
    T1 = cam_pose(2.0, -1.0, 0.3)
    xy = odom_point_of_cell(T1, 10, 4)
    m.update(frame_with({(10, 4): ROAD}), np.full(GRID.bev_shape_zx, 0.8, np.float32), T1, H_M)
    e1 = m.evidence_at(xy)
    assert e1[ROAD] == pytest.approx(0.8) and e1.sum() == pytest.approx(0.8)
    # Second pose: 1 m further along the heading and turned by 10 degrees; the same ground point.
    T2 = cam_pose(2.0 + math.cos(0.3), -1.0 + math.sin(0.3), 0.3 + math.radians(10))
    iz, ix = cell_seeing(T2, xy)
    assert (iz, ix) != (10, 4)
    m.update(frame_with({(iz, ix): ROAD}), np.full(GRID.bev_shape_zx, 0.5, np.float32), T2, H_M)
    e2 = m.evidence_at(xy)
    assert e2[ROAD] == pytest.approx(0.9 * 0.8 + 0.5, rel=1e-5)
    v = m.view()
    assert np.count_nonzero(v.observed) == 1  # exactly one odom cell, hit both times
    r, c = np.argwhere(v.observed)[0]
    assert v.origin_xy_m[0] + c * m.window.cell_m <= xy[0] < v.origin_xy_m[0] + (c + 1) * m.window.cell_m
    assert v.origin_xy_m[1] + r * m.window.cell_m <= xy[1] < v.origin_xy_m[1] + (r + 1) * m.window.cell_m
    assert v.classes[r, c] == ROAD and v.confidence[r, c] == pytest.approx(1.0)


def test_outside_the_view_keeps_evidence():
    m = LocalMap(GRID, CFG)
    T1 = cam_pose(0.0, 0.0, 0.0)
    xy = odom_point_of_cell(T1, 2, 6)
    m.update(frame_with({(2, 6): CAR}), None, T1, H_M)
    # The camera moves 3 m ahead: the cell is behind it, outside its view; many frames observe elsewhere.
    for i in range(5):
        m.update(frame_with({(15, 3): ROAD}), None, cam_pose(3.0 + 0.1 * i, 0.0, 0.0), H_M)
    assert m.evidence_at(xy)[CAR] == pytest.approx(1.0)
    assert m.lookup(xy[None])[0] == CAR


def test_car_that_disappears_decays_below_threshold_in_the_predicted_frames():
    cfg = FusionConfig(size_m=10.0, centre_ahead_m=3.0, decay_static=0.95, decay_dynamic=0.5)
    m = LocalMap(GRID, cfg)
    T = cam_pose(0.0, 0.0, 0.0)
    xy = odom_point_of_cell(T, 8, 5)
    for _ in range(6):
        m.update(frame_with({(8, 5): CAR}), None, T, H_M)
    e_car0 = sum(0.5 ** j for j in range(6))  # 1.96875
    assert m.evidence_at(xy)[CAR] == pytest.approx(e_car0)
    threshold = 0.05
    expect = math.ceil(math.log(threshold / e_car0) / math.log(0.5))  # 6 observations of road
    flip = None
    for i in range(1, expect + 1):
        m.update(frame_with({(8, 5): ROAD}), None, T, H_M)
        e = m.evidence_at(xy)
        assert e[CAR] == pytest.approx(e_car0 * 0.5 ** i, rel=1e-5)
        assert e[ROAD] == pytest.approx(sum(0.95 ** j for j in range(i)), rel=1e-5)
        assert (e[CAR] < threshold) == (i >= expect)
        if flip is None and m.lookup(xy[None])[0] == ROAD:
            flip = i
    # Road wins as soon as its evidence exceeds the car's: after one observation (1.0 > 0.984).
    assert flip == next(i for i in range(1, 10) if sum(0.95 ** j for j in range(i)) > e_car0 * 0.5 ** i) == 1


def test_recentre_by_whole_cells_shifts_content_exactly_without_reallocation():
    m = LocalMap(GRID, CFG)
    rng = np.random.default_rng(3)
    T = cam_pose(0.3, 0.2, 0.7)
    cls = rng.integers(0, len(BEV_CLASSES), GRID.bev_shape_zx).astype(np.uint8)
    m.update(cls, rng.random(GRID.bev_shape_zx).astype(np.float32), T, H_M)
    before = m.view(copy=True)
    buffers = [m._scaled, m._scale, m._classes, m._confidence]
    ptrs = [b.__array_interface__["data"][0] for b in buffers]
    nbytes = m.nbytes
    c = m.window.cell_m
    centre = np.array(before.origin_xy_m) + (m.window.n // 2 + 0.5) * c
    dx, dy = 3, -2
    m.recentre(centre + np.array([dx, dy]) * c)
    after = m.view(copy=True)
    assert after.origin_xy_m == pytest.approx((before.origin_xy_m[0] + dx * c, before.origin_xy_m[1] + dy * c))
    n = m.window.n
    # after[r, c] is the global cell before[r + dy, c + dx]; rows/columns new to the window are unknown.
    np.testing.assert_array_equal(after.classes[-dy:, : n - dx], before.classes[: n + dy, dx:])
    np.testing.assert_array_equal(after.confidence[-dy:, : n - dx], before.confidence[: n + dy, dx:])
    assert (after.classes[:, n - dx:] == 255).all() and (after.classes[: -dy, :] == 255).all()
    assert [b.__array_interface__["data"][0] for b in buffers] == ptrs and m.nbytes == nbytes
    # A jump larger than the map clears everything.
    m.recentre(centre + 100.0)
    assert (m.view().classes == 255).all()


def test_memory_is_fixed_by_size_not_by_drive_length():
    m = LocalMap(GRID, CFG)
    nbytes = m.nbytes
    rng = np.random.default_rng(0)
    for i in range(60):
        cls = rng.integers(0, 8, GRID.bev_shape_zx).astype(np.uint8)
        m.update(cls, None, cam_pose(0.7 * i, 0.1 * i, 0.05 * i), H_M)
    assert m.nbytes == nbytes
    assert m.view().observed_area_m2 <= 10.0 * 10.0


def test_long_static_run_stays_finite_and_exact():
    """Many observations fold the decay scale back into the evidence (float32 never overflows)."""
    m = LocalMap(GRID, FusionConfig(size_m=10.0, centre_ahead_m=3.0, decay_static=0.9, decay_dynamic=0.3))
    T = cam_pose(0.0, 0.0, 0.0)
    xy = odom_point_of_cell(T, 5, 5)
    for _ in range(200):
        m.update(frame_with({(5, 5): CAR}), None, T, H_M)
    e = m.evidence_at(xy)
    assert np.isfinite(e).all() and e[CAR] == pytest.approx(1 / (1 - 0.3), rel=1e-4)


def test_low_confidence_nan_and_unlisted_ids_are_not_observations():
    m = LocalMap(GRID, FusionConfig(size_m=10.0, centre_ahead_m=3.0, min_confidence=0.3))
    T = cam_pose(0.0, 0.0, 0.0)
    cls = frame_with({(3, 3): ROAD, (4, 4): ROAD, (5, 5): ROAD, (6, 6): 100})
    conf = np.full(GRID.bev_shape_zx, 0.9, np.float32)
    conf[3, 3], conf[4, 4] = 0.2, np.nan
    m.update(cls, conf, T, H_M)
    assert np.count_nonzero(m.view().observed) == 1
    assert m.lookup(odom_point_of_cell(T, 5, 5)[None])[0] == ROAD


def test_sampling_matches_per_cell_geometry():
    """Every map cell whose centre lies in an observed frame cell takes that cell (brute force via GridSpec)."""
    m = LocalMap(GRID, CFG)
    rng = np.random.default_rng(7)
    cls = rng.integers(0, 8, GRID.bev_shape_zx).astype(np.uint8)
    cls[rng.random(cls.shape) < 0.2] = 255
    for T in (cam_pose(0.37, -0.61, 2.3), cam_pose(-4.1, 2.2, -0.9)):
        m.reset()
        m.update(cls, None, T, H_M)
        v = m.view()
        n, c = m.window.n, m.window.cell_m
        gy, gx = np.mgrid[0:n, 0:n]
        xy = np.stack([v.origin_xy_m[0] + (gx.ravel() + 0.5) * c, v.origin_xy_m[1] + (gy.ravel() + 0.5) * c], 1)
        p = transform_points(inv_T(T), np.concatenate([xy, np.zeros((xy.shape[0], 1))], 1))
        iz, ix, inside = GRID.bev_cell_of(p[:, 0], p[:, 2])
        expect = np.full(n * n, 255, np.uint8)
        expect[inside] = cls[iz[inside], ix[inside]]
        agree = expect.reshape(n, n) == v.classes
        assert agree.mean() > 0.999  # cells within 1/1024 of a cell border may round the other way
        assert (v.classes != 255).sum() == pytest.approx((expect != 255).sum(), abs=3)


def test_bad_input():
    m = LocalMap(GRID, CFG)
    with pytest.raises(InputError, match="bev_classes"):
        m.update(np.zeros((3, 3), np.uint8), None, cam_pose(0, 0, 0), H_M)
    with pytest.raises(InputError, match="bev_confidence"):
        m.update(frame_with({}), np.zeros((3, 3), np.float32), cam_pose(0, 0, 0), H_M)
    bad = cam_pose(0, 0, 0)
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="T_odom_grid"):
        m.update(frame_with({(1, 1): ROAD}), None, bad, H_M)
    looking_down = make_T(np.eye(3), [0, 0, 10.0])  # optical z = odom z: the grid's ground plane is vertical
    with pytest.raises(InputError, match="tilted"):
        m.update(frame_with({(1, 1): ROAD}), None, looking_down, H_M)


def test_config_from_yaml(tmp_path):
    p = tmp_path / "fusion.yaml"
    p.write_text("size_m: 40\ndecay_dynamic: 0.4\n")
    cfg = load_fusion_config(p)
    assert cfg.size_m == 40.0 and cfg.decay_dynamic == 0.4 and cfg.decay_static == FusionConfig().decay_static
    assert load_fusion_config(None) == FusionConfig()
    p.write_text("size_m: 40\nsize: 3\n")
    with pytest.raises(ConfigError, match=r"fusion.yaml.*unknown key\(s\) \['size'\]"):
        load_fusion_config(p)
    p.write_text("decay_dynamic: 1.5\n")
    with pytest.raises(ConfigError, match="decay_dynamic"):
        load_fusion_config(p)
    with pytest.raises(ValueError, match="size_m"):
        FusionConfig(size_m=float("nan"))
