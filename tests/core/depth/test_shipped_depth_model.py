"""The shipped depth model (models/depth_lite.pt) on two frames of the sample drive, and its bad-input paths."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skyeye_core.depth import predict as predict_mod
from skyeye_core.depth.predict import TRAIN_COMMAND, default_checkpoint, predict_depth
from skyeye_core.errors import InputError
from skyeye_ros.cli import main as cli_main

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def two_frames(tmp_path_factory):
    out = tmp_path_factory.mktemp("sd") / "ex"
    assert cli_main(["extract", str(REPO / "bags" / "sample_drive"), "--out", str(out), "--every", "100",
                     "--no-progress"]) == 0
    return out


def test_predict_depth_uses_the_shipped_model_and_reaches_abs_rel_below_0_12(two_frames, capsys):
    assert default_checkpoint() == REPO / "models" / "depth_lite.pt"
    assert default_checkpoint().is_file(), f"models/depth_lite.pt is shipped; make it with `{TRAIN_COMMAND}`"
    assert default_checkpoint().stat().st_size <= 20 * 2**20
    assert cli_main(["predict-depth", str(two_frames), "--no-progress"]) == 0
    assert "using the shipped model" in capsys.readouterr().out
    assert cli_main(["eval-depth", str(two_frames), "--max-depth", "50"]) == 0
    res = json.loads((two_frames / "depth_eval.json").read_text())
    assert res["images"] == 2 and res["median_scaling"] is False
    assert res["mean"]["abs_rel"] < 0.12, res["mean"]  # 0.055 with the session-10 file (the issue-21 target: 0.12)


def test_missing_shipped_model_names_the_training_command(two_frames, tmp_path, monkeypatch):
    monkeypatch.setattr(predict_mod, "default_checkpoint", lambda: tmp_path / "models" / "depth_lite.pt")
    with pytest.raises(InputError, match="skyeye train-depth"):
        predict_depth(two_frames, None, progress=False, log=lambda *a: None)
    with pytest.raises(InputError, match="skyeye train-depth"):
        predict_depth(two_frames, tmp_path / "nope.pt", progress=False, log=lambda *a: None)


def test_checkpoint_of_another_aspect_ratio_is_a_clear_error(two_frames, tmp_path):
    from skyeye_core.config import config_to_dict
    from skyeye_core.depth.checkpoint import save_checkpoint
    from skyeye_core.depth.config import depth_config_from_dict, load_depth_profile
    from skyeye_core.depth.network import build_depth_net

    d = config_to_dict(load_depth_profile("lite"))
    d.update(name="square", image_wh=[64, 64])
    d["encoder"].update(backbone="mobilenet_v3_small", backbone_weights=None, neck_channels=16, fusion_channels=8,
                        out_channels=16)
    d["decoder"]["channels"] = [16, 8, 8]
    cfg = depth_config_from_dict(d)
    ck = tmp_path / "square.pt"
    save_checkpoint(ck, {"config": config_to_dict(cfg), "model": build_depth_net(cfg).state_dict(), "step": 0,
                         "total_steps": 1, "complete": True, "curve": [], "elapsed_s": 0.0, "rng": None})
    with pytest.raises(InputError, match="aspect"):
        predict_depth(two_frames, ck, progress=False, log=lambda *a: None)
