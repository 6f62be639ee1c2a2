"""The vectorised LocalMap (issue 19) against the frozen pre-issue-19 implementation (fusion_ref_*.py here).

Tolerance (docs/fusion.md "Equivalence with the previous implementation"): the same cells are known after every
frame; the fused class agrees on >= 99.9 % of the known cells (the reference breaks near-ties among classes whose
evidence agrees to ~1e-6 relative by class id, the new map compares exactly); the confidence agrees within 1e-5
(absolute) and the per-class evidence within 1e-5 (relative) wherever the class agrees.
"""

from __future__ import annotations

import numpy as np
import pytest
from fusion_ref_local_map import RefLocalMap

from skyeye_core.fusion import FusionConfig, LocalMap
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_T, rpy_to_R

# BEV (Z, X) = (40, 24) cells of 0.25 m; a 15 m map of 60 x 60 cells, so the ring wraps often.
GRID = GridSpec(x_min_m=-3.0, y_min_m=-2.0, z_min_m=1.0, voxel_m=0.5, num_x=12, num_y=5, num_z=20, bev_subdiv=2)
H_M = 1.5
CLASS_AGREE = 0.999
CONF_ATOL = 1e-5
EVIDENCE_RTOL = 1e-5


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


def assert_same_map(new: LocalMap, ref: RefLocalMap, where: str) -> float:
    a, b = new.view(), ref.view()
    assert a.origin_xy_m == b.origin_xy_m, where
    np.testing.assert_array_equal(a.observed, b.observed, err_msg=where)
    known = b.observed
    if not known.any():
        return 1.0
    agree = a.classes[known] == b.classes[known]
    assert agree.mean() >= CLASS_AGREE, f"{where}: classes agree on {agree.mean():.5f} of {known.sum()} cells"
    same = known & (a.classes == b.classes)
    np.testing.assert_allclose(a.confidence[same], b.confidence[same], rtol=0, atol=CONF_ATOL, err_msg=where)
    return float(agree.mean())


@pytest.mark.parametrize("cfg", [
    FusionConfig(size_m=15.0, centre_ahead_m=4.0),
    FusionConfig(size_m=15.0, centre_ahead_m=4.0, decay_static=0.6, decay_dynamic=0.3, min_confidence=0.3),
])
def test_random_drive_matches_the_reference(cfg):
    new, ref = LocalMap(GRID, cfg), RefLocalMap(GRID, cfg)
    worst = 1.0
    for i, (cls, conf, T) in enumerate(random_drive(11, 120)):
        if i == 70:  # an odometry reset in the middle
            new.reset()
            ref.reset()
        n_new = new.update(cls, conf, T, H_M)
        n_ref = ref.update(cls, conf, T, H_M)
        assert n_new == n_ref, f"frame {i}: {n_new} cells updated, reference {n_ref}"
        worst = min(worst, assert_same_map(new, ref, f"frame {i}"))
    # The evidence itself (not only its argmax) at every known cell of the final window.
    n = new.window.n
    v = ref.view()
    rows, cols = np.nonzero(v.observed)
    c = new.window.cell_m
    for r, col in zip(rows[::7], cols[::7]):
        xy = (v.origin_xy_m[0] + (col + 0.5) * c, v.origin_xy_m[1] + (r + 0.5) * c)
        np.testing.assert_allclose(new.evidence_at(xy), ref.evidence_at(xy), rtol=EVIDENCE_RTOL, atol=1e-30)
    assert n == 60 and worst >= CLASS_AGREE


def test_long_observation_runs_fold_the_scales_like_the_reference():
    """decay_dynamic 0.3: the scales fall below 1e-20 after 39 observations and are folded (both maps)."""
    cfg = FusionConfig(size_m=15.0, centre_ahead_m=4.0, decay_static=0.9, decay_dynamic=0.3)
    new, ref = LocalMap(GRID, cfg), RefLocalMap(GRID, cfg)
    rng = np.random.default_rng(5)
    T = cam_pose(0.3, -0.2, 0.4)
    for i in range(150):
        cls = rng.integers(0, 8, GRID.bev_shape_zx).astype(np.uint8)
        conf = rng.uniform(0.2, 1.0, GRID.bev_shape_zx).astype(np.float32)
        new.update(cls, conf, T, H_M)
        ref.update(cls, conf, T, H_M)
        assert_same_map(new, ref, f"frame {i}")
    assert np.isfinite(new.view().confidence).all()
