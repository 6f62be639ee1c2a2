"""Known answers for levelling a pitched camera's image to the view of a level camera (geometry/levelling.py)."""

import numpy as np
import pytest

from skyeye_core.geometry import (
    R_cam_grid_of_mount,
    level_image,
    levelling_angles_deg,
    levelling_homography,
    make_K,
    needs_levelling,
    project,
)
from skyeye_core.sim.drive import make_T_base_cam

K = make_K(200.0, 200.0, 175.5, 47.5)  # a 352 x 96 image


def test_level_mount_needs_no_levelling():
    R = R_cam_grid_of_mount(make_T_base_cam(0.0))
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)
    assert not needs_levelling(R)
    img = np.zeros((96, 352, 3), np.uint8)
    assert level_image(img, K, R) is img  # no copy, no resampling


def test_pitched_mount_rotation_and_angles():
    R = R_cam_grid_of_mount(make_T_base_cam(3.0))
    assert needs_levelling(R)
    pitch, roll = levelling_angles_deg(R)
    assert pitch == pytest.approx(3.0, abs=1e-9)
    assert roll == pytest.approx(0.0, abs=1e-9)
    # A point on the horizon straight ahead (grid (0, 0, 1)) is above the image centre of a camera looking down:
    # optical y = -sin(3 deg), z = cos(3 deg).
    np.testing.assert_allclose(R @ [0.0, 0.0, 1.0], [0.0, -np.sin(np.radians(3)), np.cos(np.radians(3))], atol=1e-12)


def test_homography_maps_level_pixel_to_real_pixel():
    R = R_cam_grid_of_mount(make_T_base_cam(3.0))
    p_grid = np.array([2.0, 1.55, 10.0])  # on the ground 10 m ahead, 2 m right
    q, _ = project(K, p_grid[None])  # where the level camera sees it
    r, _ = project(K, (R @ p_grid)[None])  # where the pitched camera sees it
    h = levelling_homography(K, R) @ np.array([q[0, 0], q[0, 1], 1.0])
    np.testing.assert_allclose(h[:2] / h[2], r[0], atol=1e-9)
    # 3 degrees down moves a ground point 10 m ahead up in the level view, by about f * tan(3 deg) near the centre
    assert q[0, 1] - r[0, 1] == pytest.approx(200.0 * np.tan(np.radians(3.0)), rel=0.1)


@pytest.mark.parametrize("pitch_deg", [3.0, -2.0])
def test_level_image_moves_a_dot_to_the_level_cameras_pixel(pitch_deg):
    R = R_cam_grid_of_mount(make_T_base_cam(pitch_deg))
    r = np.array([220.0, 60.0])  # the dot's pixel in the real (pitched) image, on a pixel centre
    ray_grid = R.T @ np.linalg.inv(K) @ np.array([r[0], r[1], 1.0])
    q, _ = project(K, ray_grid[None])  # where the level camera sees the same ray
    img = np.zeros((96, 352), np.float32)
    img[59:62, 219:222] = 1.0  # a 3 x 3 dot centred on r
    out = level_image(img, K, R)
    assert out.shape == img.shape and out.dtype == img.dtype
    ys, xs = np.nonzero(out > 0)
    w = out[ys, xs]
    centroid = np.array([np.sum(xs * w), np.sum(ys * w)]) / np.sum(w)
    np.testing.assert_allclose(centroid, q[0], atol=0.15)
    assert abs(q[0, 1] - r[1]) > 5.0  # the test would fail without levelling


def test_level_image_repeats_the_edge_outside_the_real_view():
    R = R_cam_grid_of_mount(make_T_base_cam(3.0))  # looking down: the level view's top rows are unseen
    img = np.full((96, 352, 3), 7, np.uint8)
    img[0] = 200  # the top row of the real image
    out = level_image(img, K, R)
    assert out.dtype == np.uint8 and out.shape == img.shape
    assert (out[0] == 200).all()  # repeated edge, not black


def _rolled_pitched_mount(roll_deg: float, pitch_deg: float) -> np.ndarray:
    """Optical frame in base_link, rolled about the viewing axis then pitched down (base y axis)."""
    from skyeye_core.geometry import R_BASE_CAM_OPTICAL, make_T, rpy_to_R

    R_roll_optical = rpy_to_R(0.0, 0.0, np.radians(roll_deg))  # about optical z (the viewing axis)
    R = rpy_to_R(0.0, np.radians(pitch_deg), 0.0) @ R_BASE_CAM_OPTICAL @ R_roll_optical
    return make_T(R, [1.2, 0.0, 1.55])


def test_rolled_and_pitched_mount_levels_back_to_the_level_cameras_pixels():
    T = _rolled_pitched_mount(4.0, 2.0)
    R = R_cam_grid_of_mount(T)
    pitch, roll = levelling_angles_deg(R)
    assert pitch == pytest.approx(2.0, abs=1e-6) and abs(roll) == pytest.approx(4.0, abs=0.2)
    # every pixel of the real image maps to the level camera's pixel of the same ray, through the homography
    for r in ([30.0, 20.0], [300.0, 80.0], [175.5, 47.5]):
        ray_grid = R.T @ np.linalg.inv(K) @ np.array([r[0], r[1], 1.0])
        q, _ = project(K, ray_grid[None])
        h = levelling_homography(K, R) @ np.array([q[0, 0], q[0, 1], 1.0])
        np.testing.assert_allclose(h[:2] / h[2], r, atol=1e-9)
    # the levelled frame keeps gravity as its y axis: a ground point straight below the camera is at grid (0, h, 0)
    p_grid = R.T @ (np.linalg.inv(T[:3, :3]) @ np.array([0.0, 0.0, -1.55]))
    np.testing.assert_allclose(p_grid, [0.0, 1.55, 0.0], atol=1e-12)


def test_levelling_rotation_is_none_for_a_level_or_missing_mount():
    from skyeye_core.geometry import T_cam_grid_of, levelling_rotation

    assert levelling_rotation(None) is None and levelling_rotation(make_T_base_cam(0.0)) is None
    R = levelling_rotation(make_T_base_cam(3.0))
    np.testing.assert_allclose(R, R_cam_grid_of_mount(make_T_base_cam(3.0)), atol=0)
    np.testing.assert_allclose(T_cam_grid_of(None), np.eye(4))
    T = T_cam_grid_of(R)
    np.testing.assert_allclose(T[:3, :3], R)
    np.testing.assert_allclose(T[:3, 3], 0.0)
