"""EfficientNet-Lite0 backbone: packaged ImageNet weights, key mapping that fails loudly, taps; the BEV decoder."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from skyeye_core.errors import InputError
from skyeye_core.geometry import GridSpec
from skyeye_core.model.bev_head import BevHead
from skyeye_core.model.config import BACKBONES, EncoderConfig
from skyeye_core.model.efficientnet_lite import (
    PACKAGED_SHA256,
    build_efficientnet_lite0,
    imagenet_weights_path,
    load_efficientnet_lite_weights,
    map_efficientnet_pytorch_keys,
)
from skyeye_core.model.encoder import build_encoder
from skyeye_core.model.torch_file import read_torch_file, sha256_of


def _packaged_state() -> dict:
    return read_torch_file(imagenet_weights_path("efficientnet_lite0"), "w", "w", trusted_sha256=PACKAGED_SHA256["efficientnet_lite0"])


def test_packaged_imagenet_weights_fill_every_weight():
    net = build_efficientnet_lite0()
    load_efficientnet_lite_weights(net, imagenet_weights_path("efficientnet_lite0"))
    state = _packaged_state()
    # the stem, a depthwise conv, a projection BN and the last block land where their names say
    assert torch.equal(net[0][0].weight, state["_conv_stem.weight"])
    assert torch.equal(net[4].dw[0].weight, state["_blocks.3._depthwise_conv.weight"])  # 5x5 depthwise, stride 2
    assert torch.equal(net[16].project[1].running_var, state["_blocks.15._bn2.running_var"])
    assert net[1].expand is None and net[2].expand is not None  # block 0 has expansion 1
    assert abs(sum(p.numel() for p in net.parameters()) / 1e6 - 2.96) < 0.01
    bn = net[5].dw[1]
    assert bn.momentum == pytest.approx(0.1) and bn.eps == pytest.approx(1e-3)


def test_a_legacy_format_file_is_read_only_when_its_digest_is_pinned(tmp_path):
    # torch's pre-1.6 format (the packaged ImageNet file is one): recent torch refuses it with weights_only=True
    legacy = tmp_path / "legacy.pth"
    torch.save({"w": torch.arange(3.0)}, legacy, _use_new_zipfile_serialization=False)
    with pytest.raises(InputError, match=r"legacy.pth: torch's legacy .*re-save"):
        read_torch_file(legacy, "backbone_weights", "a torch state dict")
    with pytest.raises(InputError, match=r"legacy.pth: sha256 .*expected 00000000"):
        read_torch_file(legacy, "backbone_weights", "a torch state dict", trusted_sha256="0" * 64)
    state = read_torch_file(legacy, "backbone_weights", "a torch state dict", trusted_sha256=sha256_of(legacy))
    assert torch.equal(state["w"], torch.arange(3.0))
    modern = tmp_path / "modern.pth"
    torch.save({"w": torch.ones(2)}, modern)  # zip format: the safe unpickler, no digest needed
    assert torch.equal(read_torch_file(modern, "w", "w")["w"], torch.ones(2))
    assert sha256_of(imagenet_weights_path("efficientnet_lite0")) == PACKAGED_SHA256["efficientnet_lite0"]


def test_taps_have_the_documented_strides_and_channels():
    enc = build_encoder(EncoderConfig(backbone="efficientnet_lite0", backbone_weights=None, neck_channels=16,
                                      fusion_channels=8, out_channels=8))
    taps = enc.backbone_taps(torch.rand(1, 3, 64, 128))
    assert {s: tuple(t.shape[1:]) for s, t in taps.items()} == {
        2: (16, 32, 64), 4: (24, 16, 32), 8: (40, 8, 16), 16: (112, 4, 8), 32: (320, 2, 4)}
    assert BACKBONES["efficientnet_lite0"][1] == (16, 24, 40, 112, 320)


def test_imagenet_backbone_sees_image_content():
    """Pretrained features differ between a textured image and a flat one far more than random features do."""
    torch.manual_seed(0)
    img = torch.rand(1, 3, 96, 96)
    flat = torch.full_like(img, 0.5)
    pre = build_efficientnet_lite0()
    load_efficientnet_lite_weights(pre, imagenet_weights_path("efficientnet_lite0"))
    pre.eval()
    with torch.no_grad():
        d = (pre(img) - pre(flat)).abs().mean() / pre(flat).abs().mean().clamp(min=1e-6)
    assert float(d) > 0.1


def test_key_mapping_known_names():
    w = torch.zeros(1)
    mapped = map_efficientnet_pytorch_keys({
        "_conv_stem.weight": w, "_bn0.running_mean": w, "_blocks.0._depthwise_conv.weight": w,
        "_blocks.7._expand_conv.weight": w, "_blocks.7._bn0.bias": w, "_blocks.15._bn2.weight": w,
        "_conv_head.weight": w, "_bn1.weight": w, "_fc.bias": w})
    assert sorted(mapped) == sorted(["0.0.weight", "0.1.running_mean", "1.dw.0.weight", "8.expand.0.weight",
                                     "8.expand.1.bias", "16.project.1.weight"])


def test_loader_fails_on_unknown_missing_or_misshapen_keys(tmp_path):
    state = _packaged_state()
    net = build_efficientnet_lite0()

    bad = dict(state)
    bad["_blocks.3._se_reduce.weight"] = torch.zeros(4, 144, 1, 1)
    torch.save(bad, tmp_path / "se.pth")
    with pytest.raises(InputError, match=r"se\.pth: key '_blocks\.3\._se_reduce\.weight' has no place"):
        load_efficientnet_lite_weights(net, tmp_path / "se.pth")

    missing = {k: v for k, v in state.items() if k != "_blocks.9._bn1.running_mean"}
    torch.save(missing, tmp_path / "missing.pth")
    with pytest.raises(InputError, match=r"missing\.pth: 1 weights missing \(first: 10\.dw\.1\.running_mean\)"):
        load_efficientnet_lite_weights(net, tmp_path / "missing.pth")

    shaped = dict(state)
    shaped["_blocks.2._project_conv.weight"] = torch.zeros(24, 96, 1, 1)
    torch.save(shaped, tmp_path / "shape.pth")
    with pytest.raises(InputError, match=r"3\.project\.0\.weight has shape \(24, 96, 1, 1\), expected \(24, 144, 1, 1\)"):
        load_efficientnet_lite_weights(net, tmp_path / "shape.pth")

    extra = dict(state)
    extra["_blocks.16._depthwise_conv.weight"] = torch.zeros(1)
    torch.save(extra, tmp_path / "extra.pth")
    with pytest.raises(InputError, match=r"17\.dw\.0\.weight \(from the file\) is not a weight"):
        load_efficientnet_lite_weights(net, tmp_path / "extra.pth")


def test_imagenet_weights_only_for_packaged_backbones():
    with pytest.raises(InputError, match="no packaged ImageNet weights for backbone 'mobilenet_v3_small'"):
        imagenet_weights_path("mobilenet_v3_small")
    assert EncoderConfig(backbone="efficientnet_lite0", backbone_weights="none").backbone_weights is None


# ---- BEV decoder ---------------------------------------------------------------------------------

GRID = GridSpec(x_min_m=-8.0, y_min_m=-2.0, z_min_m=0.0, voxel_m=1.0, num_x=16, num_y=3, num_z=12, bev_subdiv=4)


def _positive_decoder() -> BevHead:
    """A decoder whose convolutions average (all weights equal, positive): its response to one voxel is a
    symmetric blob, so its centre must sit on that voxel's centre in the BEV grid."""
    head = BevHead(GRID, 2, num_classes=1, decoder=(4, 4, 2)).eval()
    with torch.no_grad():
        for m in head.modules():
            if isinstance(m, torch.nn.Conv2d):
                m.weight.fill_(1.0 / m.weight[0].numel())
                if m.bias is not None:
                    m.bias.zero_()
    return head


@pytest.mark.parametrize("iz, ix", [(5, 6), (7, 9)])
def test_decoder_response_is_centred_on_the_voxel(iz, ix):
    head = _positive_decoder()
    V = torch.zeros(1, 2, GRID.num_z, GRID.num_y, GRID.num_x)
    V[0, :, iz, 1, ix] = 1.0
    with torch.no_grad():
        out = head(V)[0, 0].numpy()
    assert out.shape == GRID.bev_shape_zx
    zz, xx = np.meshgrid(np.arange(out.shape[0]), np.arange(out.shape[1]), indexing="ij")
    w = out / out.sum()
    s = GRID.bev_subdiv
    # BEV cell j's centre is voxel coordinate (j + 0.5) / s - 0.5: voxel (iz, ix) is BEV (iz + 0.5) * s - 0.5
    assert float((w * zz).sum()) == pytest.approx((iz + 0.5) * s - 0.5, abs=1e-3)
    assert float((w * xx).sum()) == pytest.approx((ix + 0.5) * s - 0.5, abs=1e-3)
    peak = np.unravel_index(np.argmax(out), out.shape)
    assert peak[0] // s == iz and peak[1] // s == ix


def test_decoder_sees_height_not_only_its_mean():
    """Two volumes with the same mean over height but different heights give different logits."""
    torch.manual_seed(0)
    head = BevHead(GRID, 2, num_classes=3, decoder=(4, 2)).eval()
    a = torch.zeros(1, 2, GRID.num_z, GRID.num_y, GRID.num_x)
    b = torch.zeros_like(a)
    a[0, 0, 4, 0, 5] = 1.0
    b[0, 0, 4, 2, 5] = 1.0
    with torch.no_grad():
        assert not torch.allclose(head(a), head(b))
    with pytest.raises(ValueError, match="does not divide the grid's bev_subdiv 4"):
        BevHead(GRID, 2, decoder=(4, 4, 4, 4))


# ---- BEV context (a small U-Net below voxel resolution) -------------------------------------------

def _with_context(seed: int = 0) -> tuple[BevHead, BevHead]:
    """A decoder head and the same head with two context levels, sharing every common weight."""
    torch.manual_seed(seed)
    plain = BevHead(GRID, 2, num_classes=3, decoder=(4, 2)).eval()
    ctx = BevHead(GRID, 2, num_classes=3, decoder=(4, 2), context=(6, 8)).eval()
    missing = ctx.load_state_dict(plain.state_dict(), strict=False).missing_keys
    assert missing and all(k.split(".")[0] in ("down", "lateral", "merge") for k in missing)
    return plain, ctx


def test_context_starts_as_the_identity():
    plain, ctx = _with_context()
    V = torch.randn(2, 2, GRID.num_z, GRID.num_y, GRID.num_x)
    with torch.no_grad():
        assert torch.allclose(plain(V), ctx(V), atol=1e-6)


def test_context_reaches_cells_the_plain_decoder_cannot():
    """One voxel at (z 1, x 1): the plain decoder (a 3x3 conv at voxel and one at half-voxel cells: a reach of about
    two voxels) leaves a cell 7 voxels away in z and 9 in x exactly where an empty volume puts it; the context levels
    (cells of 2 and 4 voxels) move it."""
    plain, ctx = _with_context(1)
    with torch.no_grad():
        for m in ctx.merge:
            m[1].weight.fill_(1.0)
    empty = torch.zeros(1, 2, GRID.num_z, GRID.num_y, GRID.num_x)
    one = empty.clone()
    one[0, :, 1, 1, 1] = 50.0
    s = GRID.bev_subdiv
    far = (slice(None), slice(None), 8 * s + 1, 10 * s + 1)
    with torch.no_grad():
        assert torch.equal(plain(one)[far], plain(empty)[far])
        assert (ctx(one)[far] - ctx(empty)[far]).abs().max() > 1e-3
        assert ctx(one).shape == plain(one).shape == (1, 3, *GRID.bev_shape_zx)


def test_context_exports_to_onnx_with_the_same_numbers(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    _, ctx = _with_context(2)
    with torch.no_grad():
        for m in ctx.merge:
            m[1].weight.fill_(0.5)
    V = torch.randn(1, 2, GRID.num_z, GRID.num_y, GRID.num_x)
    path = tmp_path / "head.onnx"
    torch.onnx.export(ctx, (V,), str(path), input_names=["V"], output_names=["logits"], opset_version=17,
                      dynamo=False)
    got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"V": V.numpy()})[0]
    with torch.no_grad():
        np.testing.assert_allclose(got, ctx(V).numpy(), atol=1e-4)


def test_context_needs_a_decoder():
    with pytest.raises(ValueError, match="context needs a decoder"):
        BevHead(GRID, 2, context=(4,))
