"""SkyEyeNet end to end on a tiny profile: gradients, image sizes, warped FV, checkpoints."""

import numpy as np
import pytest
import torch

from skyeye_core.errors import InputError
from skyeye_core.geometry import make_K, make_T, resize_intrinsics
from skyeye_core.model.checkpoint import load_checkpoint, save_checkpoint
from skyeye_core.model.config import profile_from_dict
from skyeye_core.model.skyeye import SkyEyeNet, calibrate_batchnorm
from skyeye_core.model.warp import warp_voxels

# 12 x 4 x 10 voxels of 2 m in front of the camera; BEV 2x2 cells per voxel.
TINY_GRID = {"x_min_m": -12.0, "y_min_m": -6.0, "z_min_m": 0.0, "voxel_m": 2.0,
             "num_x": 12, "num_y": 4, "num_z": 10, "bev_subdiv": 2}


def tiny_profile(sampler: str = "separable", lift_stride_v: int = 8):
    return profile_from_dict({
        "name": "tiny", "image_wh": [96, 64], "grid": TINY_GRID,
        "encoder": {"backbone": "mobilenet_v3_small", "neck_channels": 16, "fusion_channels": 8, "out_channels": 8,
                    "lift_stride_v": lift_stride_v},
        "lifting": {"depth_bins": 10, "depth_hidden": 8, "conv3d_channels": [8, 8], "sampler": sampler},
    })


def _K(wh):
    w, h = wh
    return torch.tensor(make_K(0.6 * w, 0.6 * w, (w - 1) / 2, (h - 1) / 2), dtype=torch.float32)


@pytest.mark.parametrize("sampler", ["separable", "grid_sample"])
def test_gradients_flow_from_both_heads_to_the_encoder(sampler):
    torch.manual_seed(0)
    net = SkyEyeNet(tiny_profile(sampler)).train()
    image, K = torch.rand(2, 3, 64, 96), _K((96, 64)).expand(2, 3, 3)
    first_conv = net.encoder.backbone[0][0].weight
    for head in ("fv", "bev"):
        net.zero_grad()
        out = net(image, K, heads=(head,))
        logits = out.fv_logits if head == "fv" else out.bev_logits
        assert (out.fv_logits is None) == (head != "fv")
        (logits ** 2).mean().backward()
        for p in (first_conv, net.depth_head.logits.weight, net.refine[0][0].weight):
            assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, head


def test_output_shapes_and_two_image_sizes_with_matching_intrinsics():
    torch.manual_seed(1)
    cfg = tiny_profile()
    net = calibrate_batchnorm(SkyEyeNet(cfg), torch.rand(2, 3, 64, 96), _K((96, 64)).expand(2, 3, 3))
    masks = []
    # fx = 0.62 W, not _K's 0.6 W: with 0.6 W voxel centres project exactly onto the feature map's edges
    # (u = -0.5 at x/z = -5/6), where rounding, not geometry, decides; here every centre is >= 0.087 px off.
    K0 = make_K(0.62 * 96, 0.62 * 96, 47.5, 31.5)
    for wh in ((96, 64), (192, 128)):
        K = torch.tensor(resize_intrinsics(K0, (96, 64), wh), dtype=torch.float32)[None]
        with torch.no_grad():
            out = net(torch.rand(1, 3, wh[1], wh[0]), K)
            lifted = net.lift(torch.rand(1, 3, wh[1], wh[0]), K)
        assert out.bev_logits.shape == (1, 8, *cfg.grid.bev_shape_zx)
        assert out.fv_logits.shape == (1, 10, wh[1], wh[0])
        assert out.depth_probs.shape == (1, 10, wh[1] // 8, wh[0] // 8)
        assert out.voxels.shape == (1, 8, *cfg.grid.voxel_shape_zyx)
        torch.testing.assert_close(out.depth_probs.sum(1), torch.ones(1, wh[1] // 8, wh[0] // 8))
        assert torch.isfinite(out.bev_logits).all() and out.bev_logits.std() > 1e-3
        _, _, mask = net.lifting.project(lifted.K_feat, lifted.feat_hw)
        masks.append(mask)
    # the same camera at two resolutions sees the same voxels
    assert masks[0].sum() > 10 and torch.equal(masks[0], masks[1])


def test_stage1_warped_fv_runs_and_identity_warp_changes_nothing():
    torch.manual_seed(2)
    net = SkyEyeNet(tiny_profile()).eval()
    image, K = torch.rand(1, 3, 64, 96), _K((96, 64))[None]
    with torch.no_grad():
        lifted = net.lift(image, K)
        fv0 = net.fv_logits(lifted.voxels, lifted, out_hw=(32, 48))
        same = net.fv_logits(warp_voxels(lifted.voxels, torch.eye(4), net.grid), lifted, out_hw=(32, 48))
        ahead = net.fv_logits(warp_voxels(lifted.voxels, make_T(np.eye(3), [0, 0, -4.0]), net.grid), lifted)
    assert fv0.shape == (1, 10, 32, 48) and ahead.shape == (1, 10, 64, 96)
    torch.testing.assert_close(same, fv0, atol=1e-5, rtol=1e-5)


def test_checkpoint_round_trip_keeps_profile_and_weights(tmp_path):
    torch.manual_seed(3)
    net = SkyEyeNet(tiny_profile()).eval()
    path = save_checkpoint(tmp_path / "ck" / "model.pt", net, extra={"epoch": 4})
    assert not list(path.parent.glob(".*tmp*"))
    loaded, extra = load_checkpoint(path)
    assert extra == {"epoch": 4} and loaded.cfg == net.cfg
    image, K = torch.rand(1, 3, 64, 96), _K((96, 64))[None]
    with torch.no_grad():
        torch.testing.assert_close(loaded.eval()(image, K).bev_logits, net(image, K).bev_logits)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="junk.pt"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(InputError, match="not a SkyEye checkpoint"):
        load_checkpoint(tmp_path / "other.pt")


def test_rows_at_stride_4_lift_the_same_voxels_with_both_samplers_and_train_the_fine_path():
    """``lift_stride_v: 4``: the lifted map and the depth distribution have twice the rows (64 x 96 image -> 16 x 12);
    the factorised sampler and grid_sample agree on the anisotropic map, and the fine branches get gradients."""
    torch.manual_seed(3)
    sep = SkyEyeNet(tiny_profile("separable", 4))
    with torch.no_grad():  # open the residual branches (they start at 0), so the fine path is in the comparison
        sep.encoder.fine_smooth[2].weight.fill_(0.5)
        sep.depth_head.fine_smooth[2].weight.fill_(0.5)
    sep = calibrate_batchnorm(sep, torch.rand(2, 3, 64, 96), _K((96, 64)).expand(2, 3, 3))
    gs = SkyEyeNet(tiny_profile("grid_sample", 4)).eval()
    gs.load_state_dict(sep.state_dict())
    image, K = torch.rand(1, 3, 64, 96), torch.tensor(make_K(0.62 * 96, 0.62 * 96, 47.5, 31.5),
                                                      dtype=torch.float32)[None]
    with torch.no_grad():
        a, b = sep.lift(image, K), gs.lift(image, K)
    assert a.feat_hw == (16, 12) and a.depth_probs.shape == (1, 10, 16, 12)
    assert float(a.K_feat[0, 1, 1]) == pytest.approx(0.62 * 96 / 4) and float(a.K_feat[0, 0, 0]) == pytest.approx(0.62 * 96 / 8)
    assert a.voxels.abs().sum() > 0
    torch.testing.assert_close(a.voxels, b.voxels, atol=1e-4, rtol=1e-3)  # matmul vs grid_sample rounding
    sep.train()
    out = sep(torch.rand(2, 3, 64, 96), _K((96, 64)).expand(2, 3, 3), heads=("bev",))
    (out.bev_logits ** 2).mean().backward()
    # the residual branches start at 0 (BN scale 0): their scales get the first gradients
    for p in (sep.encoder.fine_smooth[2].weight, sep.depth_head.fine_smooth[2].weight):
        assert p.grad is not None and p.grad.abs().sum() > 0
