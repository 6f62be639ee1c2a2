"""IPM known answers: a ground cell at a known forward/lateral distance samples the expected pixel."""

import numpy as np

from skyeye_core.classes import bev_id, fv_id
from skyeye_core.evaluate.ipm import ipm_bev
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, inv_T, make_K, make_T, project, rpy_to_R

# BEV cell centres on a 0.5 m lattice: x = -10 + 0.5 ix, z = 0.5 iz.
GRID = GridSpec(x_min_m=-10.25, y_min_m=-3.0, z_min_m=-0.25, voxel_m=0.5, num_x=41, num_y=10, num_z=41, bev_subdiv=1)
K = make_K(100.0, 100.0, 50.0, 40.0)
W, H = 100, 80


def _labels_with_car_at(u: int, v: int) -> np.ndarray:
    fv = np.full((H, W), fv_id("road"), np.uint8)
    fv[v, u] = fv_id("car")
    return fv


def test_level_camera_cell_samples_the_expected_pixel():
    T_base_cam = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5])
    # ground point 10 m ahead, 2 m to the right: camera point (2, 1.5, 10) -> u = 50 + 100*2/10, v = 40 + 100*1.5/10
    bev = ipm_bev(_labels_with_car_at(70, 55), K, T_base_cam, GRID)
    iz, ix = 20, 24
    assert bev[iz, ix] == bev_id("car")
    assert np.count_nonzero(bev == bev_id("car")) == 1
    # the row z = 0 (at the camera) and cells far beyond the image edge fall outside the image
    assert bev[0, ix] == 255
    assert bev[2, 0] == 255  # 1 m ahead, 10 m left: far outside
    assert bev[40, 20] == bev_id("road")  # 20 m straight ahead: v = 47.5 inside the road image


def test_camera_height_override_moves_the_sample():
    T_base_cam = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5])
    # with a 3 m height the same pixel (70, 55) is the ground point 20 m ahead, 4 m right
    bev = ipm_bev(_labels_with_car_at(70, 55), K, T_base_cam, GRID, camera_height_m=3.0)
    assert bev[40, 28] == bev_id("car")


def test_vegetation_and_sky_map_to_unknown():
    T_base_cam = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5])
    fv = np.full((H, W), fv_id("vegetation"), np.uint8)
    bev = ipm_bev(fv, K, T_base_cam, GRID)
    assert np.all(bev == 255)


def test_pitched_camera_matches_independent_projection():
    # camera pitched 5 degrees down: optical frame rotated about its x axis
    R = R_BASE_CAM_OPTICAL @ rpy_to_R(np.deg2rad(-5.0), 0.0, 0.0)
    T_base_cam = make_T(R, [0.0, 0.0, 1.5])
    # ground point 12 m ahead, 1.5 m left in base (x forward, y left): grid (levelled) x = -1.5, z = 12
    uv, z = project(K, (inv_T(T_base_cam) @ np.array([12.0, 1.5, 0.0, 1.0]))[None, :3])
    u, v = int(np.floor(uv[0, 0] + 0.5)), int(np.floor(uv[0, 1] + 0.5))
    assert 0 <= u < W and 0 <= v < H and z[0] > 0
    bev = ipm_bev(_labels_with_car_at(u, v), K, T_base_cam, GRID)
    assert bev[24, 17] == bev_id("car")
