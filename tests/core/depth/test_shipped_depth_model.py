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


def test_predict_depth_uses_the_shipped_model_and_reaches_abs_rel_below_0_2(two_frames, capsys):
    assert default_checkpoint() == REPO / "models" / "depth_lite.pt"
    assert default_checkpoint().is_file(), f"models/depth_lite.pt is shipped; make it with `{TRAIN_COMMAND}`"
    assert default_checkpoint().stat().st_size <= 20 * 2**20
    assert cli_main(["predict-depth", str(two_frames), "--no-progress"]) == 0
    assert "using the shipped model" in capsys.readouterr().out
    assert cli_main(["eval-depth", str(two_frames), "--max-depth", "50"]) == 0
    res = json.loads((two_frames / "depth_eval.json").read_text())
    assert res["images"] == 2 and res["median_scaling"] is False
    assert res["mean"]["abs_rel"] < 0.2, res["mean"]


def test_missing_shipped_model_names_the_training_command(two_frames, tmp_path, monkeypatch):
    monkeypatch.setattr(predict_mod, "default_checkpoint", lambda: tmp_path / "models" / "depth_lite.pt")
    with pytest.raises(InputError, match="skyeye train-depth"):
        predict_depth(two_frames, None, progress=False, log=lambda *a: None)
    with pytest.raises(InputError, match="skyeye train-depth"):
        predict_depth(two_frames, tmp_path / "nope.pt", progress=False, log=lambda *a: None)
