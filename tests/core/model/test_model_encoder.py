"""Encoder + fusion: shapes, tap channels, profile loading, local backbone weights."""

import pytest
import torch

from skyeye_core.config import ConfigError
from skyeye_core.errors import InputError
from skyeye_core.model.config import BACKBONES, EncoderConfig, load_profile, profile_from_dict
from skyeye_core.model.encoder import build_backbone, build_encoder, load_backbone_weights


@pytest.mark.parametrize("backbone", ["mobilenet_v3_large", "efficientnet_b0"])
def test_encoder_shapes_and_taps(backbone):
    torch.manual_seed(0)
    enc = build_encoder(EncoderConfig(backbone=backbone, neck_channels=16, fusion_channels=8, out_channels=12)).eval()
    with torch.no_grad():
        fused, wide, fine = enc(torch.rand(2, 3, 64, 96))
        taps = enc.backbone_taps(torch.rand(1, 3, 64, 96))
    assert fine is None and enc.fine_channels == 0
    assert fused.shape == (2, 12, 8, 12)
    assert wide.shape == (2, 32, 8, 12)
    assert [t.shape[1] for t in taps.values()] == list(BACKBONES[backbone][1])
    assert {s: t.shape[-1] for s, t in taps.items()} == {2: 48, 4: 24, 8: 12, 16: 6, 32: 3}
    assert torch.isfinite(fused).all()


def test_profiles_load_and_reject_unknown_keys():
    lite, paper = load_profile("lite"), load_profile("paper")
    assert lite.grid.voxel_shape_zyx == (44, 17, 48) and lite.image_wh == (704, 192)
    assert paper.grid.voxel_shape_zyx == (88, 34, 96) and paper.encoder.backbone == "efficientnet_b3"
    with pytest.raises(ConfigError, match="unknown key"):
        profile_from_dict({"name": "x", "image_wh": [64, 64], "grid": "lite", "encoder": {"bogus": 1}})
    with pytest.raises(ConfigError, match="min-corner"):
        profile_from_dict({"name": "x", "image_wh": [64, 64], "grid": "lite", "geometry": {"voxel_points": "min_corners"}})


def test_backbone_weights_load_from_local_file(tmp_path):
    torch.manual_seed(1)
    src = build_backbone("mobilenet_v3_small")
    path = tmp_path / "w.pth"
    torch.save({f"features.{k}": v for k, v in src.state_dict().items()} | {"classifier.0.weight": torch.zeros(1)}, path)
    enc = build_encoder(EncoderConfig(backbone="mobilenet_v3_small", backbone_weights=str(path),
                                      neck_channels=8, fusion_channels=8, out_channels=8))
    k = "0.0.weight"
    assert torch.equal(enc.backbone.state_dict()[k], src.state_dict()[k])
    with pytest.raises(InputError, match="not found"):
        load_backbone_weights(build_backbone("mobilenet_v3_small"), tmp_path / "missing.pth")
    torch.save({"x": torch.zeros(1)}, tmp_path / "bad.pth")
    with pytest.raises(InputError, match="missing"):
        load_backbone_weights(build_backbone("mobilenet_v3_small"), tmp_path / "bad.pth")


def test_lift_rows_at_stride_4_keep_columns_at_8():
    torch.manual_seed(0)
    cfg = EncoderConfig(backbone="mobilenet_v3_large", neck_channels=16, fusion_channels=8, out_channels=12,
                        lift_stride_v=4)
    enc = build_encoder(cfg).eval()
    with torch.no_grad():
        fused, wide, fine = enc(torch.rand(2, 3, 64, 96))
    c4 = BACKBONES["mobilenet_v3_large"][1][1]
    assert enc.fine_channels == c4
    assert fused.shape == (2, 12, 16, 12) and wide.shape == (2, 32, 8, 12) and fine.shape == (2, c4, 16, 12)
    with pytest.raises(ValueError, match="lift_stride_v=2: expected 8 or 4"):
        EncoderConfig(lift_stride_v=2)


def test_anisotropic_feature_intrinsics_put_a_pixel_on_its_feature_cell():
    """Image 704x192 -> map 88 x 48 (columns / 8, rows / 4): pixel (u, v) lies at ((u + 0.5) / 8 - 0.5,
    (v + 0.5) / 4 - 0.5) of the map (pixel-centre convention), so K_feat must project a 3-D point there."""
    from skyeye_core.model.skyeye import SkyEyeNet

    K = torch.tensor([[[276.0, 0.0, 351.5], [0.0, 276.0, 95.5], [0.0, 0.0, 1.0]]])
    Kf = SkyEyeNet.feature_intrinsics(K, (192, 704), (48, 88))[0]
    p = torch.tensor([3.0, 1.55, 20.0])  # a ground point 20 m ahead, 3 m right, camera 1.55 m up
    u, v = (K[0] @ p)[:2] / p[2]
    uf, vf = (Kf @ p)[:2] / p[2]
    assert float(uf) == pytest.approx((float(u) + 0.5) / 8 - 0.5, abs=1e-4)
    assert float(vf) == pytest.approx((float(v) + 0.5) / 4 - 0.5, abs=1e-4)
    assert float(v) == pytest.approx(95.5 + 276.0 * 1.55 / 20.0, abs=1e-4)
