"""Direct FV rendering of later frames from V0 equals warp_voxels + the FV head (one interpolation
instead of two), and the identity pose gives exactly the unwarped FV logits."""

import numpy as np
import torch
import torch.nn.functional as F

from skyeye_core.geometry import make_K, make_T, rpy_to_R
from skyeye_core.model.fv_head import FvHead
from skyeye_core.model.warp import warp_voxels
from tests.core.train.train_fixtures import TINY_GRID


def test_direct_rendering_matches_warp_then_render():
    torch.manual_seed(0)
    head = FvHead(TINY_GRID, 6, 5)
    nz, ny, nx = TINY_GRID.voxel_shape_zyx
    V0 = F.avg_pool3d(torch.randn(1, 6, nz, ny, nx), 3, 1, 1, count_include_pad=False)  # smooth field
    K_feat = torch.tensor(make_K(20.0, 20.0, 23.5, 7.5), dtype=torch.float32)[None]
    Ts = [np.eye(4), make_T(rpy_to_R(0.0, 0.05, 0.0), [0.3, 0.0, -2.0]), make_T(rpy_to_R(0.0, -0.1, 0.0), [-0.5, 0.0, -4.0])]
    with torch.no_grad():
        two_step = torch.stack([head(warp_voxels(V0, torch.tensor(T), TINY_GRID), K_feat, (16, 48), (32, 96))
                                for T in Ts], dim=1)
        T_cam0_cami = torch.tensor(np.stack([np.linalg.inv(T) for T in Ts]), dtype=torch.float32)[None]
        direct = head.render_moved(V0, K_feat, (16, 48), T_cam0_cami, (32, 96))
    assert direct.shape == (1, 3, 5, 32, 96)
    torch.testing.assert_close(direct[:, 0], two_step[:, 0], atol=1e-5, rtol=1e-5)  # identity: exact
    err = (direct - two_step).abs().mean() / two_step.abs().mean()
    assert err < 0.1  # the second interpolation of warp_voxels smooths a little


def test_training_lifting_path_gives_the_exported_path_numbers_and_gradients():
    from skyeye_core.model.lifting import VoxelLifting

    torch.manual_seed(1)
    lift = VoxelLifting(TINY_GRID, 10, sampler="separable")
    feat = torch.randn(2, 4, 8, 24, requires_grad=True)
    probs = torch.softmax(torch.randn(2, 10, 8, 24), 1).requires_grad_()
    K = torch.tensor(make_K(10.0, 10.0, 11.5, 3.5), dtype=torch.float32).expand(2, 3, 3)
    outs = []
    for training in (False, True):
        lift.train(training)
        out = lift(feat, probs, K)
        out.backward(torch.linspace(-1, 1, out.numel()).view_as(out))
        outs.append((out.detach(), feat.grad.clone(), probs.grad.clone()))
        feat.grad, probs.grad = None, None
    for a, b in zip(*outs):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)
    assert outs[0][0].abs().sum() > 0
