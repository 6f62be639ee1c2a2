"""Consecutive frames are photometrically consistent: warping with GT depth + poses explains the next frame."""

import cv2
import numpy as np

from skyeye_core.classes import fv_id
from skyeye_core.geometry import project, relative_T_cami_cam0, transform_points, unproject_depth_map
from skyeye_core.sim import SMALL_TOWN, generate_world, simulate_drive

STATIC = [fv_id(n) for n in ("road", "sidewalk", "building", "terrain", "vegetation")]


def test_depth_and_pose_warp_reconstructs_the_next_frame():
    world = generate_world(3, SMALL_TOWN)
    drive = simulate_drive(3, 40, (352, 96), world=world)
    for i in (5, 30):
        tgt, src = drive.render(i), drive.render(i + 1)
        P = unproject_depth_map(drive.K, tgt.depth_m).reshape(-1, 3)
        T_src_tgt = relative_T_cami_cam0(drive.T_odom_cam(i), drive.T_odom_cam(i + 1))
        uv, z = project(drive.K, transform_points(T_src_tgt, P))
        H, W = tgt.depth_m.shape
        ok = (np.isin(tgt.fv_labels.ravel(), STATIC) & (tgt.depth_m.ravel() > 0) & (z > 0.5)
              & (uv[:, 0] >= 1) & (uv[:, 0] < W - 2) & (uv[:, 1] >= 1) & (uv[:, 1] < H - 2))
        mx = np.where(ok, uv[:, 0], 0).astype(np.float32).reshape(H, W)
        my = np.where(ok, uv[:, 1], 0).astype(np.float32).reshape(H, W)
        warped = cv2.remap(src.rgb, mx, my, cv2.INTER_LINEAR).astype(np.float32)
        # Points visible in both frames: the source depth at the projection agrees with the warp.
        zs = cv2.remap(src.depth_m, mx, my, cv2.INTER_NEAREST).ravel()
        vis = ok & (np.abs(zs - z) < 0.05 * z + 0.1)
        assert vis.mean() > 0.4
        tgt_f = tgt.rgb.reshape(-1, 3).astype(np.float32)
        err_warp = np.abs(warped.reshape(-1, 3)[vis] - tgt_f[vis]).mean()
        err_still = np.abs(src.rgb.reshape(-1, 3).astype(np.float32)[vis] - tgt_f[vis]).mean()
        assert err_warp < 8.0 and err_warp < 0.5 * err_still, (err_warp, err_still)
        # Enough texture for matching: ground pixels have local contrast, not flat colour.
        gray = cv2.cvtColor(tgt.rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
        grad = np.abs(cv2.Sobel(gray, cv2.CV_32F, 1, 0)) + np.abs(cv2.Sobel(gray, cv2.CV_32F, 0, 1))
        road = tgt.fv_labels == fv_id("road")
        assert np.median(grad[road]) > 4.0
