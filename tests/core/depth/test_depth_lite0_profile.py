"""The issue-21 depth_lite profile: EfficientNet-Lite0 ImageNet encoder, the loss switches through train-depth."""

from __future__ import annotations

import numpy as np
import torch

from skyeye_core.classes import FV_CLASSES
from skyeye_core.config import config_to_dict
from skyeye_core.data import ArrayFrame, write_extract
from skyeye_core.depth.checkpoint import load_depth_model, save_checkpoint
from skyeye_core.depth.config import depth_config_from_dict, load_depth_profile
from skyeye_core.depth.dataset import DepthSamples, flip_batch
from skyeye_core.depth.network import build_depth_net
from skyeye_core.depth.train import train_depth
from skyeye_core.geometry import make_K, make_T
from skyeye_core.model.efficientnet_lite import PACKAGED_SHA256, imagenet_weights_path
from skyeye_core.model.torch_file import read_torch_file
from skyeye_core.sim.drive import make_T_base_cam

CAR, ROAD = FV_CLASSES.index("car"), FV_CLASSES.index("road")
WH = (64, 32)


def test_lite_profile_builds_the_imagenet_lite0_encoder_and_its_checkpoint_loads(tmp_path):
    d = config_to_dict(load_depth_profile("lite"))
    d["image_wh"] = list(WH)
    cfg = depth_config_from_dict(d)
    torch.manual_seed(0)
    net = build_depth_net(cfg)
    state = read_torch_file(imagenet_weights_path("efficientnet_lite0"), "w", "w", trusted_sha256=PACKAGED_SHA256["efficientnet_lite0"])
    stem = next(v for k, v in state.items() if k.startswith("_conv_stem"))
    assert torch.equal(net.encoder.backbone.state_dict()[next(iter(net.encoder.backbone.state_dict()))], stem)
    out = net(torch.rand(2, 3, WH[1], WH[0]))  # training mode: BatchNorm needs two values per channel
    assert {k: tuple(v.shape) for k, v in out.items()} == {2: (2, 1, 8, 16), 1: (2, 1, 16, 32), 0: (2, 1, 32, 64)}
    ck = tmp_path / "lite0.pt"
    save_checkpoint(ck, {"config": config_to_dict(cfg), "model": net.state_dict(), "step": 1, "total_steps": 1,
                         "complete": True, "curve": [], "elapsed_s": 0.0, "rng": None})
    net2, cfg2, _ = load_depth_model(ck)
    assert cfg2 == cfg and cfg2.encoder.backbone_weights == "imagenet"
    x = torch.rand(1, 3, WH[1], WH[0])
    net.eval()
    assert torch.equal(net.predict_depth(x), net2.predict_depth(x))


def _labelled_extract(out):
    """Five frames driving forward 0.5 m each over random texture; a car cut by the bottom edge at columns 40-47."""
    rng = np.random.default_rng(0)
    K = make_K(50.0, 50.0, (WH[0] - 1) / 2, (WH[1] - 1) / 2)
    lab = np.full((WH[1], WH[0]), ROAD, np.uint8)
    lab[:10] = 255
    lab[14:, 40:48] = CAR
    frames = [ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=make_T(np.eye(3), [0.0, 0.0, 0.5 * k]),
                         rgb=(rng.random((WH[1], WH[0], 3)) * 255).astype(np.uint8), fv_labels=lab) for k in range(5)]
    return write_extract(out, K, make_T_base_cam(3.0, 1.5, 0.0), frames)


def test_train_depth_with_the_new_loss_switches_runs_and_logs_them(tmp_path):
    ex = _labelled_extract(tmp_path / "ex")
    d = config_to_dict(load_depth_profile("lite"))
    d.update(name="depth_test", image_wh=list(WH))
    d["encoder"].update(backbone="mobilenet_v3_small", backbone_weights=None, neck_channels=16, fusion_channels=8,
                        out_channels=16)
    d["decoder"]["channels"] = [16, 8, 8]
    d["loss"]["motion_sweep"] = 2
    d["train"].update(steps=2, batch_size=2, log_every=1, checkpoint_every=2, num_threads=1)
    cfg = depth_config_from_dict(d)
    data = DepthSamples.from_extracts([ex], WH, cfg.loss.source_offsets, labels=True, geometric="geometric",
                                      edge_classes=(CAR,))
    assert len(data) == 3 and data.edge is not None
    assert (data.edge[0, 0, 14:, 40:48] > 0).all() and float(data.edge[0, 0, :, :40].abs().max()) == 0.0
    b = data.batch(torch.tensor([0]))
    flipped = flip_batch(b, torch.tensor([True]))
    assert torch.equal(flipped["edge"], b["edge"].flip(-1))
    res = train_depth([ex], cfg, tmp_path / "d.pt", progress=False, log=lambda *a: None)
    assert res.steps == 2 and np.isfinite(res.final_loss)
    assert {"edge_hinge", "moving_frac", "automask_frac", "ground"} <= set(res.curve[-1])
    # the extended LossConfig reads a checkpoint written before these fields existed (the shipped model's)
    old = config_to_dict(cfg)
    for k in ("mask_rule", "motion_ratio", "motion_floor", "motion_sweep", "motion_sweep_m", "edge_hinge_weight",
              "edge_hinge_margin", "edge_hinge_classes"):
        old["loss"].pop(k)
    back = depth_config_from_dict(old)
    assert back.loss.mask_rule == "class" and back.loss.edge_hinge_weight == 0.0 and back.loss.motion_sweep == 0
