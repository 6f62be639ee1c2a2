"""ONNX export: the DESIGN section 4 contract, metadata, ONNX Runtime vs torch parity, CLI."""

import json

import numpy as np
import onnx
import pytest
import torch

from skyeye_core.errors import InputError
from skyeye_core.export import METADATA_KEY, ModelMetadata, OnnxBevModel
from skyeye_core.export.onnx_export import default_intrinsics, export
from skyeye_core.geometry import resize_intrinsics
from skyeye_core.model.checkpoint import save_checkpoint
from skyeye_core.model.config import profile_from_dict
from skyeye_core.model.skyeye import SkyEyeNet, calibrate_batchnorm
from skyeye_ros.cli import main

TINY = {
    "name": "tiny", "image_wh": [128, 96],
    "grid": {"x_min_m": -12.0, "y_min_m": -6.0, "z_min_m": 0.0, "voxel_m": 2.0,
             "num_x": 12, "num_y": 4, "num_z": 10, "bev_subdiv": 2},
    "encoder": {"backbone": "mobilenet_v3_small", "neck_channels": 16, "fusion_channels": 8, "out_channels": 8},
    "lifting": {"depth_bins": 10, "depth_hidden": 8, "conv3d_channels": [8, 8], "sampler": "separable"},
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(net, onnx path): a BN-calibrated tiny network, saved as a checkpoint and exported from it."""
    torch.manual_seed(0)
    tmp = tmp_path_factory.mktemp("onnx")
    net = SkyEyeNet(profile_from_dict(TINY))
    K = torch.tensor(default_intrinsics((128, 96)), dtype=torch.float32).expand(2, 3, 3)
    calibrate_batchnorm(net, torch.rand(2, 3, 96, 128), K)
    ckpt = save_checkpoint(tmp / "tiny.pt", net)
    path = export(ckpt, tmp / "out" / "tiny.onnx", with_logits=True)
    return net, path


def _torch_bev(net, image_rgb, K):
    with torch.no_grad():
        x = torch.from_numpy(image_rgb).permute(2, 0, 1)[None].float() / 255.0
        logits = net(x, torch.tensor(K, dtype=torch.float32)[None], heads=("bev",)).bev_logits
    conf, cls = torch.softmax(logits, dim=1).max(dim=1)
    return cls[0].numpy(), conf[0].numpy(), logits[0].numpy()


def test_contract_and_metadata(exported):
    net, path = exported
    assert not list(path.parent.glob(".*tmp*"))  # written via a temporary file
    proto = onnx.load(str(path))
    ins = {i.name: i for i in proto.graph.input}
    assert set(ins) == {"image", "intrinsics"}
    assert ins["image"].type.tensor_type.elem_type == onnx.TensorProto.UINT8
    dims = [d.dim_param or d.dim_value for d in ins["image"].type.tensor_type.shape.dim]
    assert dims[0] == 1 and dims[3] == 3 and isinstance(dims[1], str) and isinstance(dims[2], str)  # dynamic H, W
    outs = {o.name: o.type.tensor_type.elem_type for o in proto.graph.output}
    assert outs == {"bev_classes": onnx.TensorProto.UINT8, "bev_confidence": onnx.TensorProto.FLOAT,
                    "bev_logits": onnx.TensorProto.FLOAT}
    meta = ModelMetadata.from_json({p.key: p.value for p in proto.metadata_props}[METADATA_KEY])
    assert meta.grid == net.cfg.grid and meta.profile == "tiny" and meta.image_wh == (128, 96)
    assert meta.outputs == ("bev_classes", "bev_confidence", "bev_logits")


@pytest.mark.parametrize("wh", [(128, 96), (224, 160)])
def test_onnx_runtime_matches_torch(exported, wh):
    net, path = exported
    model = OnnxBevModel(path, num_threads=1)
    rng = np.random.default_rng(wh[0])
    image = rng.integers(0, 256, (wh[1], wh[0], 3), dtype=np.uint8)
    K = resize_intrinsics(default_intrinsics((128, 96)), (128, 96), wh)
    res = model.run(image, K)
    cls, conf, logits = _torch_bev(net, image, K)
    assert res.classes.shape == net.cfg.grid.bev_shape_zx and res.classes.dtype == np.uint8
    assert res.confidence.dtype == np.float32
    assert len(np.unique(cls)) > 1  # a non-degenerate network
    assert (res.classes == cls).mean() >= 0.999
    assert np.abs(res.confidence - conf).max() <= 1e-3
    # float32 reassociation only: errors relative to the logit scale (an untrained net's logits are large)
    assert np.abs(res.logits - logits).max() <= 1e-3 * max(1.0, np.abs(logits).max())


def test_export_rejects_bad_arguments(tmp_path):
    with pytest.raises(InputError, match="CHECKPOINT or --random-init"):
        export(None, tmp_path / "x.onnx")
    with pytest.raises(InputError, match="--profile"):
        export(None, tmp_path / "x.onnx", random_init=True)
    with pytest.raises(InputError, match="not found"):
        export(tmp_path / "missing.pt", tmp_path / "x.onnx")
    with pytest.raises(InputError, match="multiples of 32"):
        export(None, tmp_path / "x.onnx", profile="lite", random_init=True, image_wh=(700, 190))
    assert not list(tmp_path.iterdir())


def test_cli_export_errors_and_model_report(tmp_path, capsys):
    assert main(["export", "--out", str(tmp_path / "m.onnx")]) == 1
    assert "CHECKPOINT or --random-init" in capsys.readouterr().err
    prof = tmp_path / "tiny.yaml"
    prof.write_text(json.dumps(TINY))  # JSON is YAML
    assert main(["model-report", "--profile", str(prof), "--size", "128x96", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bev_shape"] == [20, 24] and rep["voxels"] == 12 * 4 * 10
    assert 0 < rep["params_m"] < 2 and rep["gmac"] > 0
    assert main(["model-report", "--profile", "nope"]) == 1


def test_decoder_without_refinement_exports_and_matches_torch(tmp_path):
    """The lite shape (no 3-D refinement, the 2-D BEV decoder) through the ONNX contract, same classes as torch."""
    torch.manual_seed(1)
    d = json.loads(json.dumps(TINY))
    d["lifting"]["conv3d_channels"] = []
    d["bev_head"] = {"decoder": [8, 4]}
    net = SkyEyeNet(profile_from_dict(d))
    K = default_intrinsics((128, 96))
    calibrate_batchnorm(net, torch.rand(2, 3, 96, 128), torch.tensor(K, dtype=torch.float32).expand(2, 3, 3))
    path = export(save_checkpoint(tmp_path / "dec.pt", net), tmp_path / "dec.onnx")
    model = OnnxBevModel(path, num_threads=1)
    rgb = np.random.default_rng(0).integers(0, 256, (96, 128, 3), dtype=np.uint8)
    res = model.run(rgb, K)
    cls, conf, _ = _torch_bev(net, rgb, K)
    assert res.classes.shape == (10 * 2, 12 * 2) and (res.classes == cls).mean() >= 0.999
    assert np.abs(res.confidence - conf).max() < 1e-3
