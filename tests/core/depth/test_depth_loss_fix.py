"""Issue 21's loss fix, known answers: the static-warp motion mask, auto-masking, the bottom-edge hinge."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from skyeye_core.classes import FV_CLASSES
from skyeye_core.depth.config import LossConfig
from skyeye_core.depth.dataset import static_mask
from skyeye_core.depth.geometric import bottom_edge_bound
from skyeye_core.depth.losses import automask_min, depth_loss, edge_hinge_loss, motion_mask, reprojection_losses
from skyeye_core.sim.drive import make_T_base_cam

CAR, ROAD, TRUCK, BUILDING, VEG = (FV_CLASSES.index(n) for n in ("car", "road", "truck", "building", "vegetation"))
W, H, F_PX, TX_M = 96, 32, 100.0, 0.5  # camera moved 0.5 m sideways: a point at Z m shifts 50 / Z px
BG_M, PARKED_M = 10.0, 5.0
PARKED = (slice(8, 24), slice(30, 46))   # target pixels of the parked car (5 m: shifts 10 px)
MOVING = (slice(8, 24), slice(64, 80))   # target pixels of the moving car (no depth explains them)
PARKED_IN = (slice(10, 22), slice(32, 44))
MOVING_IN = (slice(10, 22), slice(66, 78))


def _scene():
    """Target and source of a textured background at 10 m with a parked car at 5 m (it follows the static warp)
    and a moving car (its pixels, and every source pixel a static warp of them could look at, are fresh noise)."""
    rng = np.random.default_rng(1)
    bg = rng.random((3, H, W + 10)).astype(np.float32)
    target = bg[:, :, 5:5 + W].copy()
    source = bg[:, :, 10:10 + W].copy()           # background: u_source = u_target - 5
    car = rng.random((3, 16, 16)).astype(np.float32)
    target[:, PARKED[0], PARKED[1]] = car
    source[:, 8:24, 20:36] = car                  # parked car: u_source = u_target - 10
    target[:, MOVING[0], MOVING[1]] = rng.random((3, 16, 16))
    source[:, 7:25, 40:81] = rng.random((3, 18, 41))
    labels = np.full((H, W), ROAD, np.uint8)
    labels[PARKED] = CAR
    labels[MOVING] = CAR
    K = torch.tensor([[F_PX, 0, W / 2], [0, F_PX, H / 2], [0, 0, 1]], dtype=torch.float32)[None]
    T = torch.eye(4)[None, None].clone()
    T[0, 0, 0, 3] = -TX_M
    return torch.from_numpy(target)[None], torch.from_numpy(source)[None, None], K, T, torch.from_numpy(labels)[None]


def _cfg(**kw):
    # the sweep 2.5 / 3.33 / 5 / 10 m (even in 1/d) contains the parked car's true depth
    base = dict(source_offsets=(1,), automask=False, smoothness_weight=0.0, full_res_scales=False, semantic_mask=True,
                mask_rule="warp", motion_sweep=4, motion_sweep_m=(2.5, 10.0), motion_floor=0.02, motion_ratio=2.0)
    return LossConfig(**{**base, **kw})


def _moving(cfg):
    target, sources, K, T, labels = _scene()
    movable = ~static_mask(labels, cfg.mask_dilate_px)
    from skyeye_core.depth.losses import sweep_error

    err = reprojection_losses(target, sources, torch.full((1, 1, H, W), BG_M), K, T).min(1, keepdim=True).values
    if cfg.motion_sweep:
        err = torch.minimum(err, sweep_error(target, sources, K, T, cfg.motion_sweep, cfg.motion_sweep_m))
    return motion_mask(err, movable, cfg.motion_ratio, cfg.motion_floor)[0, 0]


def test_warp_rule_masks_the_moving_car_and_keeps_the_parked_one():
    moving = _moving(_cfg())
    assert moving[MOVING_IN].all()
    assert not moving[PARKED_IN].any()
    assert not moving[:, :28].any() and not moving[:4].any()  # road pixels are never masked as moving
    # without the sweep the parked car, still predicted at the background's 10 m, looks like a violation
    assert _moving(_cfg(motion_sweep=0))[PARKED_IN].all()


@pytest.mark.parametrize("rule", ["warp", "class"])
def test_parked_car_gets_gradient_only_with_the_warp_rule(rule):
    target, sources, K, T, labels = _scene()
    cfg = _cfg(mask_rule=rule)
    sig = torch.full((1, 1, H, W), 0.5, requires_grad=True)
    # predicted depth 10 m everywhere (right for the background, twice too far for the parked car)
    loss, stats = depth_loss({0: sig}, lambda s: s * 0 + BG_M + (s - 0.5), target, sources, K, T, cfg,
                             movable=~static_mask(labels, 1))
    loss.backward()
    g = sig.grad[0, 0].abs()
    assert float(g[MOVING_IN].max()) == 0.0  # the moving car never enters the loss
    if rule == "warp":
        assert float(g[PARKED_IN].min()) > 0.0 and 0.08 < stats["moving_frac"] < 0.16  # car + its occlusion rim
    else:
        assert float(g[PARKED_IN].max()) == 0.0 and stats["moving_frac"] == 0.0


def test_automask_ignores_the_pixel_whose_identity_error_is_lower():
    identity = torch.tensor([[[[0.10, 0.50]], [[0.30, 0.40]]]])  # (B=1, S=2, H=1, W=2)
    reproj = torch.tensor([[[[0.30, 0.20]], [[0.25, 0.35]]]], requires_grad=True)
    best, ignored = automask_min(identity, reproj)
    assert ignored.tolist() == [[[True, False]]]
    assert torch.allclose(best, torch.tensor([[[0.10, 0.20]]]))
    best.sum().backward()
    assert reproj.grad.tolist() == [[[[0.0, 1.0]], [[0.0, 0.0]]]]  # only the warped winner of pixel 1
    b2, ign2 = automask_min(None, reproj.detach())
    assert not ign2.any() and torch.allclose(b2, torch.tensor([[[0.25, 0.20]]]))


def test_automask_in_the_loss_ignores_a_static_camera():
    target, _, K, T, _ = _scene()
    sources = target[:, None].clone()  # the camera did not move, but the pose says it did
    cfg = _cfg(automask=True, semantic_mask=False)
    sig = torch.full((1, 1, H, W), 0.5, requires_grad=True)
    loss, stats = depth_loss({0: sig}, lambda s: s * 0 + BG_M + (s - 0.5), target, sources, K, T, cfg)
    loss.backward()
    assert stats["automask_frac"] > 0.99 and float(sig.grad.abs().max()) == 0.0


def test_bottom_edge_bound_known_answer():
    K = np.array([[F_PX, 0, (W - 1) / 2], [0, F_PX, (H - 1) / 2], [0, 0, 1]])
    T = make_T_base_cam(0.0, 1.5, 0.0)  # level camera 1.5 m above the road
    lab = np.full((H, W), ROAD, np.uint8)
    lab[20:, 10] = CAR                   # cut by the bottom edge
    lab[20:28, 11] = CAR                 # stands on visible road: no bound
    lab[:, 12] = BUILDING                # whole column
    lab[20:, 13] = VEG                   # not a bounded class
    lab[16:24, 14], lab[24:, 14] = TRUCK, CAR  # only the car run touching the bottom
    lab[25:, 15] = 255                   # unlabelled at the bottom
    classes = tuple(FV_CLASSES.index(c) for c in ("building", "person", "two_wheeler", "car", "truck"))
    b = bottom_edge_bound(lab, K, T, classes)
    z = 1.5 / ((H - 0.5 - (H - 1) / 2) / F_PX)  # ray through the bottom edge v = H - 0.5 meets the road: 9.375 m
    assert z == pytest.approx(9.375)
    assert np.allclose(b[20:, 10], z) and (b[:20, 10] == 0).all()
    assert (b[:, 11] == 0).all() and np.allclose(b[:, 12], z) and (b[:, 13] == 0).all()
    assert np.allclose(b[24:, 14], z) and (b[:24, 14] == 0).all() and (b[:, 15] == 0).all()
    assert (b[:, :10] == 0).all()
    # pitched down 5 degrees: the bottom edge sees the road nearer, and the bound shrinks with it
    b5 = bottom_edge_bound(lab, K, make_T_base_cam(5.0, 1.5, 0.0), classes)
    assert 0 < b5[-1, 10] < z


def test_edge_hinge_zero_when_nearer_positive_with_positive_gradient_beyond():
    bound = torch.tensor([[[[8.0, 8.0, 0.0]]]])
    d = torch.tensor([[[[6.0, 7.9, 50.0]]]], requires_grad=True)
    loss = edge_hinge_loss(d, bound)
    loss.backward()
    assert float(loss.detach()) == 0.0 and float(d.grad.abs().max()) == 0.0  # nearer than the ground; no bound at pixel 2
    d2 = torch.tensor([[[[6.0, 16.0, 50.0]]]], requires_grad=True)
    loss2 = edge_hinge_loss(d2, bound)
    loss2.backward()
    assert float(loss2.detach()) == pytest.approx(np.log(2) / 2)  # mean over the two bounded pixels
    assert d2.grad[0, 0, 0, 1] == pytest.approx(1 / (2 * 16.0)) and d2.grad[0, 0, 0, 1] > 0  # descent: nearer
    assert d2.grad[0, 0, 0, 0] == 0 and d2.grad[0, 0, 0, 2] == 0
    m = edge_hinge_loss(torch.tensor([[[[8.5]]]]), torch.tensor([[[[8.0]]]]), margin=0.1)
    assert float(m) == 0.0  # within the 10 % slack
    assert float(edge_hinge_loss(d2, torch.zeros_like(bound))) == 0.0


def test_edge_hinge_band_of_a_negative_bound_holds_depth_between_b_and_b_times_one_plus_band():
    bound = torch.tensor([[[[-10.0, -10.0, -10.0, 8.0]]]])
    d = torch.tensor([[[[10.5, 5.0, 26.0, 16.0]]]], requires_grad=True)
    loss = edge_hinge_loss(d, bound, band_rel=0.3)
    loss.backward()
    # pixel 0 inside [10, 13]: 0; pixel 1 nearer: log 2; pixel 2 beyond 13: log 2; pixel 3 an upper bound: log 2
    assert float(loss.detach()) == pytest.approx(3 * np.log(2) / 4, rel=1e-5)
    assert d.grad[0, 0, 0, 0] == 0
    assert d.grad[0, 0, 0, 1] == pytest.approx(-1 / (4 * 5.0)) and d.grad[0, 0, 0, 1] < 0  # descent: farther
    assert d.grad[0, 0, 0, 2] == pytest.approx(1 / (4 * 26.0))  # descent: nearer
    assert float(edge_hinge_loss(torch.tensor([[[[12.9]]]]), torch.tensor([[[[-10.0]]]]), band_rel=0.3)) == 0.0


def test_depth_loss_adds_the_hinge_at_every_scale():
    target, sources, K, T, _ = _scene()
    cfg = _cfg(semantic_mask=False, edge_hinge_weight=1.0)
    bound = torch.zeros(1, 1, H, W)
    bound[..., 24:, :] = 5.0
    sig = {0: torch.full((1, 1, H, W), 0.5), 1: torch.full((1, 1, H // 2, W // 2), 0.5)}
    _, stats = depth_loss(sig, lambda s: s * 0 + 10.0, target, sources, K, T, cfg, edge_bound=bound)
    assert stats["edge_hinge"] == pytest.approx(np.log(2))
    _, near = depth_loss(sig, lambda s: s * 0 + 4.0, target, sources, K, T, cfg, edge_bound=bound)
    assert near["edge_hinge"] == 0.0
