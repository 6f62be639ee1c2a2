"""A completed run gets precise BN statistics and (explicit stage) logit adjustment, exactly once."""

import math

import torch

from skyeye_core.classes import BEV_CLASS_WEIGHTS
from skyeye_core.model.checkpoint import load_checkpoint
from skyeye_core.train import train
from skyeye_core.train.precise_bn import calibration_batches, finalise_run


def test_completed_run_has_eval_statistics_of_its_own_weights_and_adjusted_logits(tiny_extract, tiny_profile, tmp_path):
    out = tmp_path / "run"
    train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=out, labels="gt",
          overrides={"steps": 3, "batch_size": 2, "num_threads": 1}, progress=False)
    net, extra = load_checkpoint(out / "last.pt")
    assert extra["logit_adjusted"] is True and extra["bn_recalibrated"]["images"] > 0
    # Known answer: the running statistics are the plain average over the calibration batches, so recomputing them
    # from the same images gives the same buffers (eval mode then sees the statistics of the final weights).
    bn = [m for m in net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    before = [m.running_mean.clone() for m in bn]
    from skyeye_core.model.skyeye import recalibrate_batchnorm

    recalibrate_batchnorm(net, calibration_batches([tiny_extract], net.cfg.image_wh))
    assert all(torch.allclose(a, m.running_mean, atol=1e-5) for a, m in zip(before, bn))
    # Finalising again recomputes statistics but does not subtract log(w) a second time.
    bias = net.bev_head.classifier.bias.detach().clone()
    finalise_run(out / "last.pt", [tiny_extract], "explicit")
    net2, _ = load_checkpoint(out / "last.pt")
    assert torch.allclose(net2.bev_head.classifier.bias, bias)


def test_logit_adjustment_subtracts_log_class_weights(tiny_extract, tiny_profile, tmp_path):
    out = tmp_path / "run"
    train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=out, labels="gt",
          overrides={"steps": 2, "batch_size": 2, "num_threads": 1, "stop_at_step": 1}, progress=False)
    net, extra = load_checkpoint(out / "last.pt")  # stopped early: not finalised
    assert not extra.get("logit_adjusted")
    bias = net.bev_head.classifier.bias.detach().clone()
    finalise_run(out / "last.pt", [tiny_extract], "explicit")
    net2, _ = load_checkpoint(out / "last.pt")
    expect = bias - torch.tensor([math.log(w) for w in BEV_CLASS_WEIGHTS])
    assert torch.allclose(net2.bev_head.classifier.bias, expect, atol=1e-6)
