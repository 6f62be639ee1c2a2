"""``skyeye demo``: the bag summary and class histograms, the replay through a model, and the clear message
when the shipped model is missing."""

import sys
from pathlib import Path

import pytest

from skyeye_ros import demo as demo_mod
from skyeye_ros.cli import main
from skyeye_ros.demo import class_histograms
from skyeye_ros.sim_record import record_drive

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "node"))


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("demo") / "drive"
    summary = record_drive(bag, 3, (176, 48), seed=1)
    return bag, summary


def test_histograms_match_the_recorded_frames(small_bag):
    bag, summary = small_bag
    hist = class_histograms(bag)
    assert hist["fv_frames"] == 3 and hist["bev_frames"] == 3
    # every FV pixel and every BEV cell is counted exactly once
    assert sum(hist["fv"].values()) == 3 * 176 * 48
    assert sum(hist["bev"].values()) == 3 * 704 * 768
    # the road is always under the ego vehicle
    assert hist["fv"]["road"] > 0 and hist["bev"]["road"] > 0
    # and agree with what the recorder counted while writing
    assert summary["fv_histogram"].get(0, 0) == hist["fv"]["road"]
    assert summary["bev_histogram"].get(6, 0) == hist["bev"]["car"]


def test_demo_summary_of_a_bag(small_bag, capsys):
    assert main(["demo", str(small_bag[0]), "--summary-only"]) == 0
    out = capsys.readouterr().out
    assert "frames: 3 FV label images, 3 BEV ground-truth grids" in out
    assert "road" in out


def test_demo_replays_through_a_model_and_prints_the_table_and_the_page(small_bag, tmp_path, capsys):
    from node_models import make_known_model

    from skyeye_core.geometry import LITE_GRID

    model = make_known_model(tmp_path / "known.onnx", grid=LITE_GRID, image_wh=(176, 48))
    out = tmp_path / "report"
    assert main(["demo", str(small_bag[0]), "--model", str(model), "--out", str(out), "--offline"]) == 0
    printed = capsys.readouterr().out
    assert "| Method | GT? | Road |" in printed and "IPM" in printed
    assert f"report: {(out / 'index.html').resolve()}" in printed
    assert (out / "index.html").is_file() and (out / "bev.mcap").is_file()


def test_demo_without_the_shipped_model_says_so(small_bag, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(demo_mod, "SHIPPED_MODEL", tmp_path / "models" / "skyeye_lite.onnx")
    assert main(["demo", str(small_bag[0])]) == 1
    captured = capsys.readouterr()
    assert "frames: 3 FV label images" in captured.out  # the bag summary still comes first
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "no trained model at" in err[0] and "make demo-train" in err[0]


def test_demo_train_stops_clearly_at_a_missing_command(small_bag, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("skyeye_ros.cli.command_modules", lambda: [])
    assert demo_mod.demo_train(small_bag[0], out=tmp_path / "work") == 2
    out = capsys.readouterr().out
    assert "`skyeye extract` is not in this checkout yet; stopping" in out
    assert "time per step" in out


def test_demo_on_a_non_bag_fails_with_one_line(tmp_path, capsys):
    assert main(["demo", str(tmp_path / "nothing")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "skyeye demo: error:" in err[0]
