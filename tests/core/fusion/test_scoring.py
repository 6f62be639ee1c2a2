"""FusionScorer and the noisy-GT double on a synthetic striped world (known answers, small grids)."""

from __future__ import annotations

import numpy as np
import pytest

from skyeye_core.fusion import FusionConfig, FusionScorer, NoisyGtConfig, NoisyGtModel
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_T, rpy_to_R, transform_points

# BEV (Z, X) = (64, 48) cells of 0.25 m: 16 m deep, 12 m wide.
GRID = GridSpec(x_min_m=-6.0, y_min_m=-2.0, z_min_m=0.0, voxel_m=1.0, num_x=12, num_y=4, num_z=16, bev_subdiv=4)
H_M = 1.5
CFG = FusionConfig(size_m=30.0, centre_ahead_m=6.0)


def world_classes(xy: np.ndarray) -> np.ndarray:
    """The static world: 2 m stripes of classes 0..3 along odom x, a building band at |y| > 4 m."""
    k = (np.floor(xy[:, 0] / 2.0).astype(np.int64) % 4).astype(np.uint8)
    k[np.abs(xy[:, 1]) > 4.0] = 2
    return k


def gt_frame(T_odom_cam: np.ndarray) -> np.ndarray:
    x, z = GRID.bev_centres_m()
    X, Z = np.meshgrid(x, z)
    p = transform_points(T_odom_cam, np.stack([X.ravel(), np.full(X.size, H_M), Z.ravel()], 1))
    gt = world_classes(p[:, :2]).reshape(GRID.bev_shape_zx)
    gt[np.abs(X) > Z] = 255  # a 90 degree field of view
    return gt


def drive(n: int = 30):
    for i in range(n):
        yield i, make_T(rpy_to_R(0.0, 0.0, 0.01 * i) @ R_BASE_CAM_OPTICAL, [0.5 * i, 0.02 * i, H_M])


def test_perfect_predictions_score_100_everywhere():
    """Cell-aligned poses (whole-cell steps, no turn): every frame cell is exactly one map cell."""
    sc = FusionScorer(GRID, CFG)
    for i in range(8):
        T = make_T(R_BASE_CAM_OPTICAL, [0.5 * i, 0.0, H_M])
        gt = gt_frame(T)
        sc.add(gt, None, gt, T, H_M)
    r = sc.result()
    assert r["miou_present"] == pytest.approx(100.0) and r["single"]["miou_present"] == pytest.approx(100.0)
    assert r["view"]["miou_present"] == pytest.approx(100.0)
    assert r["frames"] == 8 and r["observed_area_m2"] > 0
    assert set(r["delta_pp"]) == {"map_vs_single", "view_vs_single", "near", "far"}


def test_noisy_double_is_documented_and_fusion_beats_single_frame_most_in_the_far_half():
    model = NoisyGtModel(GRID, NoisyGtConfig(frac_near=0.1, frac_far=0.5, block_cells=4, seed=1))
    T0 = next(drive(1))[1]
    gt0 = gt_frame(T0)
    pred0, conf0 = model(gt0, 0)
    known = gt0 != 255
    wrong = (pred0 != gt0) & known
    assert ((pred0 == 255) == ~known).all()  # unknown stays unknown, known cells always get a class
    frac = wrong.sum() / known.sum()
    assert abs(frac - model.corruption_fraction(gt0)) < 0.1
    half = GRID.bev_shape_zx[0] // 2
    assert wrong[half:].sum() / known[half:].sum() > wrong[:half].sum() / known[:half].sum()  # far is worse
    assert conf0[0, 0] > conf0[-1, 0] and np.allclose(conf0, conf0[:, :1])  # range only
    np.testing.assert_array_equal(model(gt0, 0)[0], pred0)  # reproducible per (seed, frame)
    sc = FusionScorer(GRID, CFG)
    for i, T in drive(30):
        gt = gt_frame(T)
        pred, conf = model(gt, i)
        sc.add(pred, conf, gt, T, H_M)
    r = sc.result()
    assert r["miou_present"] >= r["single"]["miou_present"] + 5.0
    assert r["view"]["miou_present"] >= r["single"]["miou_present"] + 5.0
    assert r["delta_pp"]["far"] > 10.0 and r["delta_pp"]["near"] > 10.0
    assert r["view"]["far"]["miou_present"] >= r["single"]["far"]["miou_present"] + 10.0
