"""The road plane of a depth map and the extrinsics correction it implies, on exact planes (known answers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyeye_core.classes import FV_CLASSES
from skyeye_core.depth.geometric import geometric_depth
from skyeye_core.depth.ground_fit import (
    corrected_T_base_cam,
    estimate_ground,
    extrinsics_plane,
    fit_plane,
    road_points,
    tilt_deg,
)
from skyeye_core.geometry import make_K, make_T, rpy_to_R
from skyeye_core.sim import make_T_base_cam

ROAD, SKY = FV_CLASSES.index("road"), FV_CLASSES.index("sky")
W, H = 320, 96
K = make_K(150.0, 150.0, 159.5, 47.5)


def _road_only() -> np.ndarray:
    lab = np.full((H, W), SKY, np.uint8)
    lab[50:] = ROAD
    return lab


def _rolled(T: np.ndarray, roll_deg: float) -> np.ndarray:
    """``T`` with the camera rolled about base x by ``roll_deg`` (position kept)."""
    return make_T(rpy_to_R(math.radians(roll_deg), 0.0, 0.0) @ T[:3, :3], T[:3, 3])


def test_a_point_on_the_road_lands_on_the_fitted_plane_at_the_camera_height():
    T = make_T_base_cam(3.0, 1.55, 1.2)
    lab = _road_only()
    depth = geometric_depth(lab, K, T)  # the exact road plane of T
    P = road_points(depth, lab, K, stride=1)
    # pixel (u=200, v=80) at depth d back-projects to d * K^-1 [200 80 1]
    d = depth[80, 200]
    assert np.any(np.all(np.isclose(P, [(200 - 159.5) / 150 * d, (80 - 47.5) / 150 * d, d], atol=1e-5), axis=1))
    n, h, rms = fit_plane(P)
    n_ext, h_ext = extrinsics_plane(T)
    assert h == pytest.approx(1.55, abs=1e-4) and h_ext == pytest.approx(1.55)
    assert np.allclose(n, n_ext, atol=1e-5) and rms < 1e-4
    assert tilt_deg(T, n) == pytest.approx((0.0, 0.0), abs=1e-3)


@pytest.mark.parametrize("error_deg", [2.0, -1.5])
def test_a_pitch_recorded_wrong_by_e_degrees_is_found_and_corrected(error_deg):
    T_true = make_T_base_cam(3.0, 1.55, 1.2)
    T_rec = make_T_base_cam(3.0 + error_deg, 1.55, 1.2)  # /tf_static says the camera looks further down by E
    lab = _road_only()
    depth = geometric_depth(lab, K, T_true)  # what the camera really sees
    est = estimate_ground([(depth, lab, K)] * 3, T_rec)
    assert est.frames_used == 3 and est.pitch_deg == pytest.approx(-error_deg, abs=0.01)
    assert est.roll_deg == pytest.approx(0.0, abs=0.01) and est.height_m == pytest.approx(1.55, abs=1e-3)
    assert np.allclose(est.T_corrected, T_true, atol=1e-4)
    # the corrected extrinsics give the true road depth back
    assert np.allclose(geometric_depth(lab, K, est.T_corrected)[lab == ROAD], depth[lab == ROAD], rtol=1e-3)
    # ... and the --T-base-cam string round-trips to the same transform
    x, y, z, r, p, yw = (float(v) for v in est.T_base_cam_arg().split())
    assert np.allclose(make_T(rpy_to_R(r, p, yw), [x, y, z]), est.T_corrected, atol=1e-4)


def test_roll_and_height_errors_are_found():
    T_true = _rolled(make_T_base_cam(2.0, 1.40, 1.2), 1.0)
    T_rec = make_T_base_cam(2.0, 1.55, 1.2)  # recorded: no roll, 15 cm too high
    lab = _road_only()
    depth = geometric_depth(lab, K, T_true)
    est = estimate_ground([(depth, lab, K)], T_rec)
    assert est.roll_deg == pytest.approx(1.0, abs=0.02) and est.pitch_deg == pytest.approx(0.0, abs=0.02)
    assert est.height_m == pytest.approx(1.40, abs=1e-3) and est.recorded_height_m == pytest.approx(1.55)
    assert np.allclose(est.T_corrected[:3, :3], T_true[:3, :3], atol=1e-4)
    assert est.T_corrected[2, 3] == pytest.approx(1.40, abs=1e-3)  # 10 % off: beyond the network's scale, corrected


def test_a_height_within_the_tolerance_is_kept_and_one_odd_frame_does_not_move_the_median():
    T_rec = make_T_base_cam(2.0, 1.55, 1.2)
    lab = _road_only()
    good = geometric_depth(lab, K, make_T_base_cam(2.0, 1.58, 1.2))  # 2 % higher: within a network's scale error
    odd = geometric_depth(lab, K, make_T_base_cam(12.0, 1.58, 1.2))  # one frame on a 10-degree ramp
    est = estimate_ground([(good, lab, K)] * 4 + [(odd, lab, K)], T_rec)
    assert est.frames_used == 5 and est.height_m == pytest.approx(1.58, abs=1e-3)
    assert est.T_corrected[2, 3] == pytest.approx(1.55)  # the recorded height is kept
    assert est.pitch_deg == pytest.approx(0.0, abs=1e-3)  # the median ignores the ramp (a mean: -2 degrees)
    assert est.pitch_mad_deg == pytest.approx(0.0, abs=1e-3)
    T_fit = estimate_ground([(good, lab, K)], T_rec, height_tolerance_rel=0.01).T_corrected
    assert T_fit[2, 3] == pytest.approx(1.58, abs=1e-3)  # a tighter tolerance takes the fitted height


def test_outliers_off_the_road_do_not_move_the_plane_and_too_few_points_give_none():
    T = make_T_base_cam(3.0, 1.55, 1.2)
    lab = _road_only()
    depth = geometric_depth(lab, K, T)
    noisy = depth.copy()
    noisy[60:66, :40] *= 0.6  # a car mislabelled as road: 40 % nearer
    n, h, _ = fit_plane(road_points(noisy, lab, K, stride=1))
    assert h == pytest.approx(1.55, abs=0.01) and tilt_deg(T, n) == pytest.approx((0.0, 0.0), abs=0.05)
    assert estimate_ground([(np.zeros_like(depth), lab, K)], T) is None  # no depth: no estimate
    assert fit_plane(np.zeros((10, 3))) is None


def test_corrected_T_without_tilt_only_changes_the_height():
    T = make_T_base_cam(1.0, 1.55, 1.2)
    n, _ = extrinsics_plane(T)
    T2 = corrected_T_base_cam(T, n, 1.7)
    assert np.allclose(T2[:3, :3], T[:3, :3]) and T2[2, 3] == pytest.approx(1.7) and np.allclose(T2[:2, 3], T[:2, 3])
