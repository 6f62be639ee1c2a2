"""Drives through the generated town: depth/BEV/label agreement, poses, determinism, bad input."""

import numpy as np
import pytest

from skyeye_core.classes import BEV_CLASSES, FV_SKY, fv_id, fv_to_bev
from skyeye_core.errors import InputError
from skyeye_core.geometry import (
    PAPER_GRID,
    R_BASE_CAM_OPTICAL,
    inv_T,
    make_T,
    scale_intrinsics,
    transform_points,
    unproject_depth_map,
)
from skyeye_core.sim import KITTI360_K, SMALL_TOWN, camera_K, generate_world, render_frame, simulate_drive
from skyeye_core.sim.bev_gt import levelled_T_odom_cam

WH = (352, 96)
GROUND = [fv_id("road"), fv_id("sidewalk"), fv_id("terrain")]


@pytest.fixture(scope="module")
def world():
    return generate_world(3, SMALL_TOWN)


@pytest.fixture(scope="module", params=[0.0, 4.0], ids=["level", "pitch4"])
def drive_frames(request, world):
    drive = simulate_drive(3, 160, WH, pitch_deg=request.param, world=world)
    return drive, [drive.render(i) for i in (0, 70, 150)]


def test_intrinsics_are_the_scaled_kitti360_ones():
    K = camera_K((704, 192))
    np.testing.assert_allclose(K, scale_intrinsics(KITTI360_K, 0.5, 192 / 376))
    assert KITTI360_K[0, 0] == 552.554 and KITTI360_K[0, 2] == 682.049 and KITTI360_K[1, 2] == 238.770


def test_back_projected_ground_pixels_land_on_bev_cells_of_their_class(drive_frames):
    drive, frames = drive_frames
    for fr in frames:
        P = unproject_depth_map(drive.K, fr.depth_m).reshape(-1, 3)
        T_cam = drive.T_odom_cam(fr.index)
        P_level = transform_points(inv_T(levelled_T_odom_cam(T_cam)) @ T_cam, P)
        lab = fr.fv_labels.ravel()
        iz, ix, inside = PAPER_GRID.bev_cell_of(P_level[:, 0], P_level[:, 2])
        sel = np.isin(lab, GROUND) & (fr.depth_m.ravel() > 0) & inside
        assert sel.sum() > 2000
        agree = np.mean(fr.bev_gt[iz[sel], ix[sel]] == fv_to_bev(lab[sel]))
        assert agree >= 0.95, agree
        # Ground pixels lie on the ground: 1.55 m (road) or 1.40 m (raised) below the levelled camera.
        assert np.all(np.abs(P_level[sel, 1] - 1.475) < 0.08)


def test_labels_and_depth_agree(drive_frames):
    _, frames = drive_frames
    for fr in frames:
        sky = fr.fv_labels == FV_SKY
        assert sky.any() and np.all(fr.depth_m[sky] == 0)
        labelled = ~sky & (fr.fv_labels != 255)
        assert np.all(fr.depth_m[labelled] > 0) and np.all(np.isfinite(fr.depth_m))
        assert fr.rgb.shape == (WH[1], WH[0], 3) and fr.rgb.dtype == np.uint8
        assert fr.bev_gt.shape == PAPER_GRID.bev_shape_zx and fr.bev_gt.dtype == np.uint8


def test_class_mix_is_urban(drive_frames):
    _, frames = drive_frames
    fv = np.bincount(np.concatenate([f.fv_labels.ravel() for f in frames]), minlength=256)
    bev = np.bincount(np.concatenate([f.bev_gt.ravel() for f in frames]), minlength=256)[: len(BEV_CLASSES)]
    bev_frac = bev / bev.sum()
    assert bev_frac[0] > 0.15 and bev_frac[1] > 0.05  # road and sidewalk
    assert bev_frac[2] > 0.02 and bev_frac[3] > 0.02  # building and terrain
    assert bev_frac[4] + bev_frac[5] < 0.02  # people and two-wheelers are rare
    for name in ("road", "sidewalk", "building", "vegetation", "sky"):
        assert fv[fv_id(name)] > 0


def test_camera_pose_chain_and_odometry_integration(world):
    drive = simulate_drive(3, 60, (176, 48), pitch_deg=2.0, world=world)
    np.testing.assert_allclose(drive.T_base_cam[:3, 3], [1.2, 0.0, 1.55])
    # Level-pitched optical axis points forward and 2 degrees down.
    z_axis = drive.T_base_cam[:3, 2]
    np.testing.assert_allclose(z_axis, [np.cos(np.deg2rad(2)), 0, -np.sin(np.deg2rad(2))], atol=1e-12)
    fr = drive.render(30)
    again = render_frame(world, fr.T_odom_base @ drive.T_base_cam, drive.K, (176, 48), 3.0)
    assert np.array_equal(again.depth_m, fr.depth_m) and np.array_equal(again.rgb, fr.rgb)
    # Integrating the odometry twist (v, yaw rate) at 10 Hz reproduces the camera positions.
    pos = drive.T_odom_base[0][:2, 3].copy()
    yaw = np.arctan2(drive.T_odom_base[0][1, 0], drive.T_odom_base[0][0, 0])
    dist = 0.0
    for i in range(1, 60):
        v0, w0 = drive.twist[i - 1]
        v1, w1 = drive.twist[i]
        mid = yaw + 0.5 * 0.1 * 0.5 * (w0 + w1)
        pos += 0.1 * 0.5 * (v0 + v1) * np.array([np.cos(mid), np.sin(mid)])
        yaw += 0.1 * 0.5 * (w0 + w1)
        dist += 0.1 * 0.5 * (v0 + v1)
    cam_true = drive.T_odom_cam(59)[:3, 3]
    cam_integrated = np.array([*pos, 0.0]) + make_T(np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]), [0, 0, 0])[:3, :3] @ drive.T_base_cam[:3, 3]
    assert dist > 25.0
    assert np.linalg.norm(cam_true - cam_integrated) < 0.01 * dist


def test_odometry_noise_drifts_but_rendering_uses_the_true_pose(world):
    from skyeye_core.sim.drive import with_config

    cfg = with_config(SMALL_TOWN, odom_noise_trans_m=0.02, odom_noise_yaw_deg=0.2)
    noisy = simulate_drive(3, 40, (176, 48), config=cfg, world=world)
    clean = simulate_drive(3, 40, (176, 48), world=world)
    err = np.linalg.norm(noisy.T_odom_base[-1][:3, 3] - clean.T_odom_base[-1][:3, 3])
    assert 0.0 < err < 5.0
    np.testing.assert_array_equal(noisy.T_odom_base_true, clean.T_odom_base)
    assert np.array_equal(noisy.render(39).depth_m, clean.render(39).depth_m)


def test_same_inputs_same_frames(world):
    T = make_T(R_BASE_CAM_OPTICAL, [*world.ego.path.pts[40], 1.55])
    K = camera_K((176, 48))
    a = render_frame(world, T, K, (176, 48), 1.0)
    b = render_frame(generate_world(3, SMALL_TOWN, cache=False), T, K, (176, 48), 1.0)
    for f in ("rgb", "fv_labels", "depth_m", "bev_gt"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    c = render_frame(world, T, K, (176, 48), 1.1)  # other time: other sensor noise
    assert not np.array_equal(a.rgb, c.rgb)


@pytest.mark.parametrize("size", [(0, 10), (704, 0), (1408, 100), (100, 376), (-5, 5), (100000, 27000)])
def test_impossible_sizes_are_refused(size):
    with pytest.raises(InputError, match="size"):
        camera_K(size)


@pytest.mark.parametrize("frames", [0, -3, 2.5, True])
def test_bad_frame_counts_are_refused(frames, world):
    with pytest.raises(InputError, match="frames"):
        simulate_drive(3, frames, (176, 48), world=world)


def test_too_long_a_drive_and_bad_pitch_are_refused(world):
    with pytest.raises(InputError, match="horizon"):
        simulate_drive(3, 100000, (176, 48), world=world)
    with pytest.raises(InputError, match="pitch"):
        simulate_drive(3, 5, (176, 48), pitch_deg=80.0, world=world)
    with pytest.raises(InputError, match="T_odom_cam"):
        render_frame(world, np.eye(3), camera_K((176, 48)), (176, 48), 0.0)
