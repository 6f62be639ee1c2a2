"""--init into a profile that grows the checkpoint's network (rows at stride 4, BEV context levels): the added
modules start as the identity, so the grown network begins where the checkpoint was; any other difference fails."""

import copy

import pytest
import torch
import torch.nn.functional as F

from skyeye_core.errors import InputError
from skyeye_core.geometry import make_K
from skyeye_core.model.checkpoint import save_checkpoint
from skyeye_core.model.config import profile_from_dict
from skyeye_core.model.skyeye import SkyEyeNet
from skyeye_core.train.trainer import _load_init

BASE = {
    "name": "tiny", "image_wh": [96, 64],
    "grid": {"x_min_m": -12.0, "y_min_m": -6.0, "z_min_m": 0.0, "voxel_m": 2.0, "num_x": 12, "num_y": 4, "num_z": 8,
             "bev_subdiv": 2},
    "encoder": {"backbone": "mobilenet_v3_small", "neck_channels": 16, "fusion_channels": 8, "out_channels": 8},
    "lifting": {"depth_bins": 8, "depth_hidden": 8, "conv3d_channels": [], "sampler": "separable"},
    "bev_head": {"decoder": [8, 4]},
}


def _profile(lift_stride_v=8, context=()):
    d = copy.deepcopy(BASE)
    d["encoder"]["lift_stride_v"] = lift_stride_v
    d["bev_head"]["context"] = list(context)
    return profile_from_dict(d)


def _checkpoint(tmp_path, **kw):
    torch.manual_seed(0)
    net = SkyEyeNet(_profile(**kw)).eval()
    with torch.no_grad():  # non-trivial BN statistics, so "the same numbers" means something
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 1.5)
    return net, save_checkpoint(tmp_path / "ckpt.pt", net)


IMAGE = torch.rand(1, 3, 64, 96)
K = torch.tensor(make_K(60.0, 60.0, 47.5, 31.5), dtype=torch.float32)[None]


def test_context_grown_from_a_checkpoint_gives_its_bev_logits_exactly(tmp_path, capsys):
    old, path = _checkpoint(tmp_path)
    grown = SkyEyeNet(_profile(context=(8, 8)))
    _load_init(grown, path)
    assert "grows the network by" in capsys.readouterr().err
    grown.eval()
    with torch.no_grad():
        torch.testing.assert_close(grown(IMAGE, K, heads=("bev",)).bev_logits, old(IMAGE, K, heads=("bev",)).bev_logits,
                                   atol=1e-6, rtol=1e-6)


def test_rows_grown_from_a_checkpoint_start_as_its_upsampled_maps(tmp_path):
    old, path = _checkpoint(tmp_path)
    grown = SkyEyeNet(_profile(lift_stride_v=4))
    _load_init(grown, path)
    grown.eval()
    with torch.no_grad():
        f8, w8, _ = old.encoder(IMAGE)
        f4, w4, fine = grown.encoder(IMAGE)
        assert f4.shape[-2:] == (16, 12) and f8.shape[-2:] == (8, 12)
        torch.testing.assert_close(f4, F.interpolate(f8, size=(16, 12), mode="bilinear", align_corners=False))
        torch.testing.assert_close(w4, w8)
        # the 1x1 logits commute with the bilinear upsampling of the hidden map
        up = F.interpolate(old.depth_head(w8), size=(16, 12), mode="bilinear", align_corners=False)
        torch.testing.assert_close(grown.depth_head(w4, fine), up, atol=1e-4, rtol=1e-4)  # conv/resize order


def test_a_checkpoint_cannot_be_shrunk_or_changed_elsewhere(tmp_path):
    _, path = _checkpoint(tmp_path, context=(8,))
    with pytest.raises(InputError, match="weights do not match the profile"):
        _load_init(SkyEyeNet(_profile()), path)
    _, path = _checkpoint(tmp_path, lift_stride_v=4)
    with pytest.raises(InputError, match="differs from the training profile 'tiny' in encoder"):
        _load_init(SkyEyeNet(_profile()), path)
    _, path = _checkpoint(tmp_path)
    wider = copy.deepcopy(BASE)
    wider["encoder"]["out_channels"] = 12
    with pytest.raises(InputError, match="in encoder"):
        _load_init(SkyEyeNet(profile_from_dict(wider)), path)
