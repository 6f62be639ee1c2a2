"""``skyeye demo`` and its class histograms on a tiny simulated bag."""

from skyeye_ros.cli import main
from skyeye_ros.demo import class_histograms
from skyeye_ros.sim_record import record_drive


def test_histograms_match_the_recorded_frames(tmp_path):
    bag = tmp_path / "drive"
    summary = record_drive(bag, 3, (176, 48), seed=1)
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


def test_demo_command_on_a_bag(tmp_path, capsys):
    bag = tmp_path / "drive"
    record_drive(bag, 2, (176, 48), seed=2, compressed=True)
    assert main(["demo", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "frames: 2 FV label images, 2 BEV ground-truth grids" in out
    assert "road" in out


def test_demo_on_a_non_bag_fails_with_one_line(tmp_path, capsys):
    assert main(["demo", str(tmp_path / "nothing")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "skyeye demo: error:" in err[0]
