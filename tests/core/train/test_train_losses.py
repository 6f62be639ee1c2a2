"""Known answers of the losses: OHEM on labelled pixels, step weights, and the implicit loss that
prefers the true ego-motion to a wrong one on a hand-built voxel scene."""

import math

import numpy as np
import pytest
import torch

from skyeye_core.geometry import make_K, make_T
from skyeye_core.model.fv_head import FvHead
from skyeye_core.train.losses import implicit_step_weights, ohem_cross_entropy
from tests.core.train.train_fixtures import TINY_GRID


def _ce(logits, t):
    return -torch.log_softmax(logits, 0)[t].item()


def test_ohem_ranks_labelled_pixels_only_and_weights_by_class():
    logits = torch.tensor([[[[2.0, 0.0, 1.0, 3.0]], [[0.0, 1.0, 1.0, 0.0]]]])  # (1, 2, 1, 4)
    target = torch.tensor([[[0, 0, 255, 255]]])
    w = torch.tensor([1.0, 2.0])
    l0, l1 = _ce(logits[0, :, 0, 0], 0), _ce(logits[0, :, 0, 1], 0)  # both class 0 (weight 1)
    # labelled only: 2 labelled pixels, keep ceil(0.5 * 2) = 1 -> the larger loss
    assert ohem_cross_entropy(logits, target, w, ohem=0.5) == pytest.approx(max(l0, l1), rel=1e-6)
    # the official ranking over all 4 pixels keeps 2: both labelled ones
    assert ohem_cross_entropy(logits, target, w, ohem=0.5, count_ignored=True) == pytest.approx((l0 + l1) / 2, rel=1e-6)
    # class weight 2 doubles a class-1 pixel's loss
    t1 = torch.tensor([[[1, 255, 255, 255]]])
    assert ohem_cross_entropy(logits, t1, w, ohem=1.0) == pytest.approx(2 * _ce(logits[0, :, 0, 0], 1), rel=1e-6)
    # an image without labels contributes 0 (and a finite gradient)
    lg = logits.clone().requires_grad_()
    loss = ohem_cross_entropy(lg, torch.full((1, 1, 4), 255), w)
    loss.backward()
    assert loss.item() == 0.0 and torch.isfinite(lg.grad).all()


def test_step_weights_are_the_reference_linspace():
    assert implicit_step_weights(6) == pytest.approx([1.0, 0.84, 0.68, 0.52, 0.36, 0.2])


CAR, ROAD = 8, 0


def _scene(p):
    """Class one-hot (10,) of a world (= camera 0) point: road slab below 1 m, a car box ahead right."""
    x, y, z = p
    f = np.zeros(10, np.float32)
    if 2.0 <= x <= 7.0 and -1.0 <= y <= 1.0 and 8.0 <= z <= 13.0:
        f[CAR] = 1.0
    elif y >= 1.0:
        f[ROAD] = 1.0
    return f


def _voxelise(T_cam0_cami):
    """V (1, 10, Z, Y, X) of the scene seen from camera i (voxel centres carried into camera 0)."""
    xs, ys, zs = TINY_GRID.voxel_centres_m()
    V = np.zeros((10, len(zs), len(ys), len(xs)), np.float32)
    for a, z in enumerate(zs):
        for b, y in enumerate(ys):
            for c, x in enumerate(xs):
                p0 = T_cam0_cami[:3, :3] @ np.array([x, y, z]) + T_cam0_cami[:3, 3]
                V[:, a, b, c] = _scene(p0)
    return torch.from_numpy(V)[None]


def test_implicit_loss_is_lower_with_the_true_pose_than_a_wrong_one():
    head = FvHead(TINY_GRID, 10, 10, depth_samples=20)
    with torch.no_grad():
        head.classifier.weight.copy_(200.0 * torch.eye(10)[:, :, None, None])
        head.classifier.bias.zero_()
    K_feat = torch.tensor(make_K(20.0, 20.0, 23.5, 7.5), dtype=torch.float32)[None]
    feat_hw = (16, 48)
    T_true = make_T(np.eye(3), [-1.0, 0.0, -4.0])  # camera i: 4 m ahead, 1 m right of camera 0 (T_cami_cam0)
    V0 = _voxelise(np.eye(4))
    Vi = _voxelise(np.linalg.inv(T_true))
    with torch.no_grad():
        own = head(Vi, K_feat, feat_hw)  # what camera i sees of the scene
        labels = own.argmax(1)
        labels[own.abs().amax(1) < 1e-6] = 255  # rays that meet nothing
        assert (labels == CAR).sum() > 5 and (labels == ROAD).sum() > 5

        def loss(T_cami_cam0):
            T = torch.tensor(np.linalg.inv(T_cami_cam0), dtype=torch.float32)[None, None]
            logits = head.render_moved(V0, K_feat, feat_hw, T)[:, 0]
            return ohem_cross_entropy(logits, labels, None, ohem=1.0).item()

        true = loss(T_true)
        for wrong in (make_T(np.eye(3), [-4.0, 0.0, -4.0]), make_T(np.eye(3), [-1.0, 0.0, 0.0]), np.eye(4)):
            assert true < 0.5 * loss(wrong)
    assert math.isfinite(true)
