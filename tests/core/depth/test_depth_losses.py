"""Photometric warp with known poses, SSIM, smoothness, depth scaling, metrics."""

import numpy as np
import pytest
import torch
from depth_scene import K_for, pose, render

from skyeye_core.depth.losses import photometric_error, smoothness_loss, ssim_loss, warp_source
from skyeye_core.depth.metrics import depth_metrics
from skyeye_core.depth.network import sigmoid_to_depth
from skyeye_core.geometry import make_T, relative_T_cami_cam0

WH = (128, 64)


def _t(img):
    return torch.from_numpy(img.transpose(2, 0, 1).copy()).float()[None] / 255.0


def _err(T_src_tgt, depth, tgt, src, K):
    warped, valid = warp_source(src, depth, K, torch.from_numpy(T_src_tgt).float()[None])
    e = photometric_error(warped, tgt)
    return float(e[valid].mean()), float(valid.float().mean())


def test_warp_with_gt_depth_and_pose_reconstructs_target_while_wrong_pose_does_not():
    K = K_for(WH)
    T_tgt, T_src = pose(0), pose(1)  # the source is 0.8 m further down the corridor
    tgt_rgb, tgt_depth = render(K, T_tgt, WH)
    src_rgb, _ = render(K, T_src, WH)
    tgt, src = _t(tgt_rgb), _t(src_rgb)
    depth = torch.from_numpy(tgt_depth)[None, None]
    Kt = torch.from_numpy(K).float()[None]
    T_ok = relative_T_cami_cam0(T_tgt, T_src)
    good, cover = _err(T_ok, depth, tgt, src, Kt)
    wrong = T_ok @ make_T(np.eye(3), [0.4, 0.0, 0.0])  # 0.4 m lateral error
    bad, _ = _err(wrong, depth, tgt, src, Kt)
    no_motion, _ = _err(np.eye(4), depth, tgt, src, Kt)
    assert cover > 0.6
    assert good < 0.06
    assert bad > 3 * good and no_motion > 3 * good


def test_warp_identity_is_exact():
    K = torch.from_numpy(K_for((16, 8))).float()[None]
    img = torch.rand(1, 3, 8, 16)
    warped, valid = warp_source(img, torch.full((1, 1, 8, 16), 5.0), K, torch.eye(4)[None])
    assert bool(valid.all())
    torch.testing.assert_close(warped, img, atol=1e-5, rtol=0)


def test_warp_known_pixel_shift():
    # a source camera 1 m to the right sees a point at 10 m depth 0.1 * fx pixels further left
    K = torch.tensor([[[20.0, 0.0, 7.5], [0.0, 20.0, 3.5], [0.0, 0.0, 1.0]]])
    src = torch.arange(16.0).repeat(8, 1)[None, None].repeat(1, 3, 1, 1)  # value = column index
    T_src_tgt = torch.eye(4)[None].clone()
    T_src_tgt[0, 0, 3] = -1.0  # target points are 1 m further left in the source camera
    warped, valid = warp_source(src, torch.full((1, 1, 8, 16), 10.0), K, T_src_tgt)
    assert float(warped[0, 0, 4, 8]) == pytest.approx(8 - 2.0, abs=1e-4)  # fx * 1 / 10 = 2 px
    assert not bool(valid[0, 0, 4, 0]) and bool(valid[0, 0, 4, 8])


def test_ssim_and_photometric_error():
    x = torch.rand(1, 3, 16, 16)
    assert float(ssim_loss(x, x).max()) < 1e-5
    assert float(photometric_error(x, x).max()) < 1e-5
    assert float(photometric_error(x, 1 - x).mean()) > 0.2


def test_smoothness_prefers_disparity_edges_at_image_edges():
    img = torch.zeros(1, 3, 8, 8)
    img[..., 4:] = 1.0  # vertical image edge between columns 3 and 4
    d_at_edge = torch.ones(1, 1, 8, 8)
    d_at_edge[..., 4:] = 2.0
    d_elsewhere = torch.ones(1, 1, 8, 8)
    d_elsewhere[..., 2:] = 2.0
    assert float(smoothness_loss(d_at_edge, img)) < float(smoothness_loss(d_elsewhere, img))


def test_sigmoid_to_depth_range():
    d = sigmoid_to_depth(torch.tensor([0.0, 1.0]), 0.1, 80.0)
    assert d.tolist() == pytest.approx([80.0, 0.1])


def test_depth_metrics_known_answer():
    gt = np.array([[10.0, 20.0], [0.0, 40.0]])
    m = depth_metrics(gt * 1.1, gt)
    assert m["abs_rel"] == pytest.approx(0.1)
    assert m["a1"] == 1.0 and m["pixels"] == 3
    m2 = depth_metrics(gt * 1.9, gt)
    assert m2["a1"] == 0.0 and m2["a2"] == 0.0 and m2["a3"] == 1.0
    assert m2["rmse"] == pytest.approx(0.9 * np.sqrt((100 + 400 + 1600) / 3))
