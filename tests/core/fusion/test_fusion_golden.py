"""The fused map's numbers pinned on a seeded random drive (issue 19: any rewrite of LocalMap must keep them).

Until the third wave this compared LocalMap with a frozen copy of the pre-issue-19 implementation; after the
rewrite was reverted the two were the same code, so the copy could not fail and was removed. The numbers below
were produced by ``LocalMap`` at commit 157c53e (identical to that reference) on this drive. Tolerances
(docs/fusion.md): per-class counts of the fused class within 0.1 % of the known cells (near-ties among classes
whose evidence agrees to ~1e-6 may flip with the float summation order of another CPU), the mean confidence
within 1e-5, the evidence summed over the known cells within 1e-5 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

from skyeye_core.fusion import FusionConfig, LocalMap
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_T, rpy_to_R

# BEV (Z, X) = (40, 24) cells of 0.25 m; a 15 m map of 60 x 60 cells, so the ring wraps often.
GRID = GridSpec(x_min_m=-3.0, y_min_m=-2.0, z_min_m=1.0, voxel_m=0.5, num_x=12, num_y=5, num_z=20, bev_subdiv=2)
H_M = 1.5


def cam_pose(x: float, y: float, yaw: float) -> np.ndarray:
    return make_T(rpy_to_R(0.0, 0.0, yaw) @ R_BASE_CAM_OPTICAL, [x, y, H_M])


def random_drive(seed: int, frames: int):
    """Poses of a random walk (steps up to 1.2 m, turns up to 25 degrees, a few teleports inside the map) and
    frames of blob-like classes with holes (255), unlisted ids, NaN / low / zero confidences and None frames."""
    rng = np.random.default_rng(seed)
    x = y = yaw = 0.0
    nz, nx = GRID.bev_shape_zx
    for i in range(frames):
        if i and rng.random() < 0.05:
            x, y = x + rng.uniform(-4, 4), y + rng.uniform(-4, 4)
        step = rng.uniform(0.0, 1.2)
        yaw += rng.uniform(-0.45, 0.45)
        x, y = x + step * np.cos(yaw), y + step * np.sin(yaw)
        coarse = rng.integers(0, 8, (nz // 4 + 1, nx // 4 + 1)).astype(np.uint8)
        cls = np.repeat(np.repeat(coarse, 4, 0), 4, 1)[:nz, :nx].copy()
        noise = rng.random(cls.shape)
        cls[noise < 0.15] = rng.integers(0, 8, int((noise < 0.15).sum()))
        cls[noise > 0.9] = 255
        cls[(noise > 0.88) & (noise <= 0.885)] = 100  # not a class of the model
        if rng.random() < 0.2:
            conf = None
        else:
            conf = rng.uniform(0.05, 1.0, cls.shape).astype(np.float32)
            conf[rng.random(cls.shape) < 0.02] = np.nan
            conf[rng.random(cls.shape) < 0.02] = 0.0
        yield cls, conf, cam_pose(x, y, yaw)



# (config, cells updated over the drive, map origin, known cells, fused-class histogram, mean confidence,
#  evidence per class summed over the known cells)
GOLDEN = [
    (FusionConfig(size_m=15.0, centre_ahead_m=4.0), 99486, (38.75, -12.25), 2555,
     [378, 333, 523, 467, 194, 247, 193, 220], 0.504581868648529,
     [894.55712890625, 862.1644897460938, 1098.5611572265625, 997.607421875, 541.1748046875, 579.2614135742188,
      493.85760498046875, 536.1743774414062]),
    (FusionConfig(size_m=15.0, centre_ahead_m=4.0, decay_static=0.6, decay_dynamic=0.3, min_confidence=0.3), 78401,
     (38.75, -12.25), 2512, [314, 305, 395, 353, 278, 311, 268, 288], 0.6551125645637512,
     [452.3583984375, 419.339111328125, 538.2302856445312, 500.76971435546875, 321.0078125, 345.48809814453125,
      280.8226013183594, 320.35589599609375]),
]


@pytest.mark.parametrize("golden", GOLDEN, ids=["defaults", "fast_decay_min_conf"])
def test_random_drive_keeps_its_pinned_numbers(golden):
    cfg, updated, origin, known, hist, mean_conf, evidence = golden
    m = LocalMap(GRID, cfg)
    n = 0
    for i, (cls, conf, T) in enumerate(random_drive(11, 120)):
        if i == 70:  # an odometry reset in the middle
            m.reset()
        n += m.update(cls, conf, T, H_M)
    v = m.view()
    k = v.observed
    assert n == updated and v.origin_xy_m == pytest.approx(origin) and int(k.sum()) == known
    got = np.bincount(v.classes[k], minlength=8)[:8]
    assert np.abs(got - np.array(hist)).sum() <= max(2, int(0.001 * known)), got.tolist()
    assert float(np.mean(v.confidence[k])) == pytest.approx(mean_conf, abs=1e-5)
    rows, cols = np.nonzero(k)
    c = m.window.cell_m
    ev = np.array([m.evidence_at((v.origin_xy_m[0] + (col + 0.5) * c, v.origin_xy_m[1] + (r + 0.5) * c))
                   for r, col in zip(rows, cols)])
    np.testing.assert_allclose(ev.sum(axis=0), evidence, rtol=1e-5)
    assert m.window.n == 60


def test_long_observation_runs_fold_the_scales_and_stay_finite():
    """decay_dynamic 0.3: the scales fall below 1e-20 after 39 observations and are folded; the map stays finite,
    its confidences in [0, 1], and cells seen as car in every frame stay car."""
    cfg = FusionConfig(size_m=15.0, centre_ahead_m=4.0, decay_static=0.9, decay_dynamic=0.3)
    m = LocalMap(GRID, cfg)
    rng = np.random.default_rng(5)
    T = cam_pose(0.3, -0.2, 0.4)
    for _ in range(150):
        cls = rng.integers(0, 8, GRID.bev_shape_zx).astype(np.uint8)
        cls[:4, :4] = 6  # always car
        conf = rng.uniform(0.2, 1.0, GRID.bev_shape_zx).astype(np.float32)
        m.update(cls, conf, T, H_M)
    v = m.view()
    assert np.isfinite(v.confidence).all() and (v.confidence[v.observed] >= 0).all()
    assert (v.confidence[v.observed] <= 1.0 + 1e-6).all()
    car = np.zeros(GRID.bev_shape_zx, np.uint8)
    car[:4, :4] = 1
    m2 = LocalMap(GRID, cfg)
    m2.update(np.where(car == 1, 6, 255).astype(np.uint8), None, T, H_M)
    car_cells = m2.view().observed  # where the always-car cells land in the map
    assert car_cells.any() and (v.classes[car_cells] == 6).all()
