"""Depth training lowers the loss, resumes from its checkpoint; predict and eval round trip."""

import json

import numpy as np
import pytest
from depth_scene import write_corridor_extract

from skyeye_core.config import config_to_dict
from skyeye_core.data import Extract
from skyeye_core.data.files import write_depth_npy
from skyeye_core.depth import losses as losses_mod
from skyeye_core.depth.config import depth_config_from_dict, load_depth_profile
from skyeye_core.depth.evaluate import eval_depth
from skyeye_core.depth.predict import predict_depth
from skyeye_core.depth.train import curve_path, train_depth
from skyeye_core.errors import InputError

QUIET = dict(progress=False, log=lambda *a: None)


def tiny_profile(steps: int, **train):
    d = config_to_dict(load_depth_profile("lite"))
    d["name"] = "depth_test"
    d["image_wh"] = [64, 32]
    d["max_depth_m"] = 60.0
    d["encoder"].update(backbone="mobilenet_v3_small", backbone_weights=None, neck_channels=16, fusion_channels=8,
                        out_channels=16)
    d["decoder"]["channels"] = [16, 8, 8]
    d["augment"] = {"flip": True, "colour_jitter": 0.0}
    d["loss"].update(semantic_mask=False, ground_weight=0.0, edge_hinge_weight=0.0)  # the corridor has no FV labels
    d["train"].update(**{"steps": steps, "batch_size": 4, "lr": 1e-3, "checkpoint_every": 10, "log_every": 10,
                         "num_threads": 1, **train})
    return depth_config_from_dict(d)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    return write_corridor_extract(tmp_path_factory.mktemp("ex") / "corridor", n=12)


def test_packaged_profiles_load():
    lite, paper = load_depth_profile("lite"), load_depth_profile("paper")
    assert lite.image_wh == (704, 192) and paper.encoder.backbone == "efficientnet_b3"
    assert (lite.encoder.backbone, lite.encoder.backbone_weights) == ("efficientnet_lite0", "imagenet")
    assert lite.loss.mask_rule == "warp" and lite.loss.edge_hinge_weight > 0 and lite.loss.automask
    assert paper.loss.ssim_weight == 0.85 and paper.train.lr == 1e-4


def test_a_few_hundred_steps_lower_the_loss(corridor, tmp_path):
    res = train_depth([corridor], tiny_profile(150, batch_size=2), tmp_path / "d.pt", **QUIET)
    losses = [p["loss"] for p in res.curve]
    assert res.steps == 150 and len(losses) == 15
    assert np.mean(losses[-3:]) < 0.85 * np.mean(losses[:2])
    curve = json.loads(curve_path(tmp_path / "d.pt").read_text())
    assert curve["curve"][-1]["step"] == 150
    again = train_depth([corridor], tiny_profile(150, batch_size=2), tmp_path / "d.pt", **QUIET)
    assert again.already_complete


def test_training_resumes_from_its_checkpoint(corridor, tmp_path, monkeypatch):
    prof = tiny_profile(8, checkpoint_every=4, log_every=4)
    ref = train_depth([corridor], prof, tmp_path / "ref.pt", **QUIET)
    real = losses_mod.depth_loss
    calls = {"n": 0}

    def dying(*a, **k):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return real(*a, **k)

    import skyeye_core.depth.train as train_mod

    monkeypatch.setattr(train_mod, "depth_loss", dying)
    with pytest.raises(KeyboardInterrupt):
        train_depth([corridor], prof, tmp_path / "cut.pt", **QUIET)
    monkeypatch.setattr(train_mod, "depth_loss", real)
    logs = []
    res = train_depth([corridor], prof, tmp_path / "cut.pt", progress=False, log=logs.append)
    assert any("resuming at step 4" in line for line in logs)
    assert [p["step"] for p in res.curve] == [4, 8]
    assert res.curve[-1]["loss"] == pytest.approx(ref.curve[-1]["loss"], rel=1e-4)
    with pytest.raises(InputError, match="another profile"):
        train_depth([corridor], tiny_profile(8, checkpoint_every=4, log_every=4, lr=5e-4), tmp_path / "cut.pt", **QUIET)
    with pytest.raises(InputError, match="must be larger"):
        train_depth([corridor], tiny_profile(6, checkpoint_every=4, log_every=4), tmp_path / "cut.pt", **QUIET)
    # a longer schedule extends the finished run from where it stopped
    logs = []
    longer = train_depth([corridor], tiny_profile(12, checkpoint_every=4, log_every=4), tmp_path / "cut.pt",
                         progress=False, log=logs.append)
    assert any("extending the schedule from 8 to 12" in line for line in logs)
    assert longer.steps == 12 and [p["step"] for p in longer.curve] == [4, 8, 12]


def test_time_limit_stops_with_a_resumable_checkpoint(corridor, tmp_path):
    res = train_depth([corridor], tiny_profile(50), tmp_path / "t.pt", time_limit_s=0.0, **QUIET)
    assert res.steps == 1 and not res.already_complete
    from skyeye_core.depth.checkpoint import load_checkpoint

    assert load_checkpoint(tmp_path / "t.pt")["complete"] is False


def test_predict_then_eval(corridor, tmp_path, capsys):
    ckpt = tmp_path / "d.pt"
    train_depth([corridor], tiny_profile(2), ckpt, **QUIET)
    assert predict_depth(corridor, ckpt, **QUIET) == 12
    ex = Extract(corridor)
    pred = ex.depth_pred(3)
    assert pred.shape == (32, 64) and np.load(ex.path("depth_pred", 3)).dtype == np.float16
    assert np.all((pred >= 0.09) & (pred <= 60.1))
    assert predict_depth(corridor, ckpt, **QUIET) == 0  # resume: nothing left to do
    res = eval_depth(corridor, log=print)
    assert res["images"] == 12 and 0 <= res["mean"]["a1"] <= 1
    assert "abs rel" in capsys.readouterr().out
    assert (corridor / "depth_eval.md").read_text().startswith("| | abs rel")


def test_eval_known_answer(tmp_path):
    ex_dir = write_corridor_extract(tmp_path / "c", n=3, wh=(32, 16))
    ex = Extract(ex_dir)
    for f in ex.frames:
        write_depth_npy(ex.path("depth_pred", f.index), ex.depth_gt(f.index) * 1.1)
    res = eval_depth(ex_dir, log=lambda *a: None)
    assert res["mean"]["abs_rel"] == pytest.approx(0.1, abs=2e-3)  # float16 storage
    assert res["mean"]["a1"] == 1.0 and res["median_scaling"] is False
    bands = [b for b in res["bands"] if b["pixels"]]
    assert len(bands) >= 2 and all(b["abs_rel"] == pytest.approx(0.1, abs=2e-3) for b in bands)
    with pytest.raises(InputError, match="nothing to evaluate"):
        eval_depth(write_corridor_extract(tmp_path / "d", n=2, wh=(32, 16)), log=lambda *a: None)


def test_eval_per_class_known_answer(tmp_path):
    """FV labels split the image: 'car' pixels predicted 1.5x too far, the rest exact; per class and within 10 m."""
    from skyeye_core.classes import FV_CLASSES
    from skyeye_core.data.files import write_label_png

    ex_dir = write_corridor_extract(tmp_path / "c", n=3, wh=(32, 16))
    ex = Extract(ex_dir)
    car, road = FV_CLASSES.index("car"), FV_CLASSES.index("road")
    for f in ex.frames:
        gt = ex.depth_gt(f.index)
        sem = np.full(gt.shape, road, np.uint8)
        sem[:, :8] = car  # the left quarter
        write_label_png(ex.path("fv_semantic", f.index), sem)
        pred = gt.copy()
        pred[:, :8] *= 1.5
        write_depth_npy(ex.path("depth_pred", f.index), pred)
    car_gt = np.concatenate([ex.depth_gt(f.index)[:, :8].ravel() for f in ex.frames])
    car_gt = car_gt[(car_gt > 1e-3) & (car_gt <= 80)]
    res = eval_depth(ex_dir, near_m=1e6, log=lambda *a: None)
    by = {c["class"]: c for c in res["classes"]}
    assert set(by) == {"car", "road"}
    assert by["car"]["all"]["abs_rel"] == pytest.approx(0.5, abs=3e-3)  # float16 storage
    assert by["car"]["all"]["a1"] == 0.0 and by["road"]["all"]["a1"] == 1.0
    assert by["road"]["all"]["abs_rel"] == pytest.approx(0.0, abs=2e-3)
    assert by["car"]["all"]["pixels"] == car_gt.size
    assert by["car"]["near"] == by["car"]["all"]  # near_m beyond every depth: near == all
    near_m = float(np.median(car_gt))  # the near split is by GT depth (the prediction is 1.5x farther everywhere)
    res = eval_depth(ex_dir, near_m=near_m, log=lambda *a: None)
    near = {c["class"]: c["near"] for c in res["classes"]}
    assert 0 < near["car"]["pixels"] == int(np.count_nonzero(car_gt <= near_m)) < car_gt.size
    assert near["car"]["abs_rel"] == pytest.approx(0.5, abs=3e-3)
    res = eval_depth(ex_dir, near_m=1e-6, log=lambda *a: None)  # nothing that near
    assert all(c["near"]["pixels"] == 0 for c in res["classes"])
    assert "| car |" in (ex_dir / "depth_eval.md").read_text()


def test_init_starts_a_new_run_from_another_checkpoints_weights_and_refuses_another_network(corridor, tmp_path):
    import torch

    from skyeye_core.depth.checkpoint import load_checkpoint
    from skyeye_core.depth.predict import checkpoint_digest

    train_depth([corridor], tiny_profile(3), tmp_path / "a.pt", **QUIET)
    a = load_checkpoint(tmp_path / "a.pt")
    frozen = tiny_profile(1, lr=1e-12)  # one step that moves no weight by 1e-8: the weights are where the run started
    train_depth([corridor], frozen, tmp_path / "b.pt", init=tmp_path / "a.pt", **QUIET)
    train_depth([corridor], frozen, tmp_path / "c.pt", **QUIET)  # the same without --init
    b, c = load_checkpoint(tmp_path / "b.pt"), load_checkpoint(tmp_path / "c.pt")
    params = [k for k, v in a["model"].items() if v.is_floating_point() and "running" not in k]
    assert all(torch.allclose(b["model"][k], a["model"][k], rtol=0, atol=1e-8) for k in params)
    assert not all(torch.allclose(c["model"][k], a["model"][k], rtol=0, atol=1e-3) for k in params)
    assert b["step"] == 1 and b["init"] == {"path": str(tmp_path / "a.pt"), "sha256_16": checkpoint_digest(tmp_path / "a.pt")}
    d = config_to_dict(tiny_profile(1))
    d["max_depth_m"] = 80.0
    with pytest.raises(InputError, match=r"a\.pt: config\.max_depth_m is 60\.0, the run's network needs 80\.0"):
        train_depth([corridor], depth_config_from_dict(d), tmp_path / "e.pt", init=tmp_path / "a.pt", **QUIET)
    with pytest.raises(InputError, match="missing.pt: --init checkpoint not found"):
        train_depth([corridor], frozen, tmp_path / "f.pt", init=tmp_path / "missing.pt", **QUIET)
    assert not (tmp_path / "e.pt").exists() and not (tmp_path / "f.pt").exists()
