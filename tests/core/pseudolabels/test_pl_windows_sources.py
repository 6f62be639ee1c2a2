"""One source of truth for the window (the extract's windows.json) and the geometric / fused depth sources."""

import json

import numpy as np
import pytest
from pl_toy_world import write_toy_extract

from skyeye_core.data import Extract, WindowConfig
from skyeye_core.data.files import write_depth_npy
from skyeye_core.depth.fused import FusedDepthConfig
from skyeye_core.depth.geometric import GeometricDepthConfig
from skyeye_core.errors import InputError
from skyeye_core.pseudolabels.config import PseudolabelConfig
from skyeye_core.pseudolabels.runner import plan_targets, pseudolabel
from skyeye_ros.cli import main as cli_main


def test_pseudolabel_uses_exactly_the_window_of_windows_json(tmp_path):
    # what `skyeye extract --pseudolabel-window 2,10` writes (tests/ros/extract checks the flag -> windows.json)
    d = write_toy_extract(tmp_path / "toy", num_frames=16, window=WindowConfig(pseudolabel_before=2,
                                                                               pseudolabel_after=10))
    ex = Extract(d)
    targets, missing, _ = plan_targets(ex, PseudolabelConfig(), "gt")
    src = dict(targets)
    assert src[5] == tuple(range(3, 16)) and src[0] == tuple(range(0, 11)) and src[15] == tuple(range(13, 16))
    assert missing == []
    assert cli_main(["pseudolabel", str(d), "--depth", "gt", "--quiet"]) == 0
    rep = json.loads((d / "pseudolabels" / "report.json").read_text())
    assert rep["params"]["windows"] == {"source": "windows.json", "pseudolabel_before": 2, "pseudolabel_after": 10}
    assert rep["depth_source"] == "gt"


NO_CURB = PseudolabelConfig(geometric=GeometricDepthConfig(raised_height_m=0.0))  # the toy sidewalk has no curb


def test_geometric_needs_no_depth_files_and_names_itself(tmp_path):
    d = write_toy_extract(tmp_path / "toy", num_frames=8, depth_gt=False)
    rep = pseudolabel(d, depth="geometric", config=NO_CURB, progress=False)
    assert rep["depth_source"] == "geometric" and rep["frames"]["written"] == 8
    # the toy street is flat: the geometry alone labels the road almost perfectly; the sidewalk loses a little to
    # facades placed from their contact row (f = 78 px: one pixel row at 20 m is 3 m of depth)
    assert rep["quality"]["iou"]["road"] > 95 and rep["quality"]["iou"]["sidewalk"] > 80


def test_fused_needs_depth_pred_and_matches_geometric_when_the_network_agrees(tmp_path):
    d = write_toy_extract(tmp_path / "toy", num_frames=8)
    with pytest.raises(InputError, match="predict-depth"):
        pseudolabel(d, depth="fused", progress=False)
    ex = Extract(d)
    for f in ex.frames:
        write_depth_npy(ex.path("depth_pred", f.index), ex.depth_gt(f.index))
    geo = pseudolabel(d, depth="geometric", config=NO_CURB, progress=False, out_dir=tmp_path / "geo")
    fused = pseudolabel(d, depth="fused", config=NO_CURB, progress=False, out_dir=tmp_path / "fused")
    assert fused["depth_source"] == "fused"
    assert abs(fused["quality"]["iou"]["road"] - geo["quality"]["iou"]["road"]) < 2.0
    assert fused["frames"]["geometry_rejected"] == 0 and "geometry_rejected_hint" not in fused["frames"]


def test_fused_counts_and_names_the_frames_whose_road_disagrees_with_the_extrinsics(tmp_path, capsys):
    from skyeye_ros.commands.pseudolabel import format_summary

    d = write_toy_extract(tmp_path / "toy", num_frames=8)
    ex = Extract(d)
    for f in ex.frames:  # the network sees the road 25 % farther than the extrinsics' plane (log 0.22 > 0.07)
        write_depth_npy(ex.path("depth_pred", f.index), ex.depth_gt(f.index) * 1.25)
    rep = pseudolabel(d, depth="fused", config=NO_CURB, progress=False, out_dir=tmp_path / "fused")
    assert rep["frames"]["geometry_rejected"] == 8
    assert "8 of 8 frame(s)" in rep["frames"]["geometry_rejected_hint"]
    assert "warning: 8 of 8 frame(s)" in format_summary({**rep, "path": "x"}) and "T_base_cam" in format_summary({**rep, "path": "x"})
    assert "geometry_rejected" not in pseudolabel(d, depth="gt", progress=False, out_dir=tmp_path / "gt")["frames"]


def test_depth_with_lift_ipm_warns_that_it_is_ignored(tmp_path, capsys):
    d = write_toy_extract(tmp_path / "toy", num_frames=6)
    cfg = tmp_path / "ipm.yaml"
    cfg.write_text("lift: ipm\n")
    rep = pseudolabel(d, depth="gt", config=cfg, progress=False)
    assert "ignored" in capsys.readouterr().err and rep["depth_source"] == "ipm"


def test_geometric_without_extrinsics_says_what_is_needed(tmp_path):
    d = write_toy_extract(tmp_path / "toy", num_frames=6)
    m = json.loads((d / "manifest.json").read_text())
    m["T_base_cam"] = np.eye(4).reshape(-1).tolist()  # camera on the ground: no usable extrinsics
    (d / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InputError, match="tf_static"):
        pseudolabel(d, depth="geometric", progress=False)


def _miscalibrate(d, pitch_error_deg: float) -> None:
    """Rewrite the toy extract as if /tf_static had the camera pitched ``pitch_error_deg`` further down than it is:
    the manifest's T_base_cam and every frame's T_odom_cam = T_odom_base T_base_cam (what `skyeye extract` writes)."""
    import math

    from skyeye_core.geometry import inv_T, make_T, rpy_to_R

    m = json.loads((d / "manifest.json").read_text())
    T_true = np.asarray(m["T_base_cam"], np.float64).reshape(4, 4)
    T_wrong = make_T(rpy_to_R(0.0, math.radians(pitch_error_deg), 0.0) @ T_true[:3, :3], T_true[:3, 3])
    m["T_base_cam"] = T_wrong.reshape(-1).tolist()
    (d / "manifest.json").write_text(json.dumps(m))
    rows = [json.loads(line) for line in (d / "frames.jsonl").read_text().splitlines() if line.strip()]
    for r in rows:
        T = np.asarray(r["T_odom_cam"], np.float64).reshape(4, 4) @ inv_T(T_true) @ T_wrong
        r["T_odom_cam"] = T.reshape(-1).tolist()
    (d / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_fused_recalibrates_a_pitch_error_from_the_networks_road_and_says_how_to_fix_it(tmp_path):
    from skyeye_ros.commands.pseudolabel import format_summary

    d = write_toy_extract(tmp_path / "toy", num_frames=8)
    ex = Extract(d)
    for f in ex.frames:  # a network as good as the GT: it sees the true road
        write_depth_npy(ex.path("depth_pred", f.index), ex.depth_gt(f.index))
    good = pseudolabel(d, depth="geometric", config=NO_CURB, progress=False, out_dir=tmp_path / "good")
    good_fused = pseudolabel(d, depth="fused", config=NO_CURB, progress=False, out_dir=tmp_path / "good_fused")
    assert not good_fused["extrinsics_check"]["applied"] and abs(good_fused["extrinsics_check"]["pitch_correction_deg"]) < 0.01
    T_true = Extract(d).T_base_cam
    _miscalibrate(d, 2.0)
    bad = pseudolabel(d, depth="geometric", config=NO_CURB, progress=False, out_dir=tmp_path / "bad")
    fused = pseudolabel(d, depth="fused", config=NO_CURB, progress=False, out_dir=tmp_path / "fused")
    chk = fused["extrinsics_check"]
    assert chk["applied"] and chk["pitch_correction_deg"] == pytest.approx(-2.0, abs=0.05)
    assert np.allclose(np.asarray(chk["T_base_cam_corrected"]), T_true, atol=2e-3)
    assert fused["frames"]["geometry_rejected"] == 0  # the corrected plane agrees with the network
    assert bad["quality"]["miou"] < good["quality"]["miou"] - 5  # a 2-degree error costs the geometry ...
    assert fused["quality"]["miou"] == pytest.approx(good_fused["quality"]["miou"], abs=1.0)  # ... the correction wins it back
    assert "--T-base-cam '" in format_summary({**fused, "path": "x"})
    off = PseudolabelConfig(geometric=NO_CURB.geometric, fused=FusedDepthConfig(recalibrate_deg=None))
    assert "extrinsics_check" not in pseudolabel(d, depth="fused", config=off, progress=False, out_dir=tmp_path / "off")
    # a rerun with the same correction resumes; the same output without it is refused, naming the correction
    again = pseudolabel(d, depth="fused", config=NO_CURB, progress=False, out_dir=tmp_path / "fused")
    assert again["frames"]["resumed"] == fused["frames"]["written"] > 0
    with pytest.raises(InputError, match="T_base_cam_corrected"):
        pseudolabel(d, depth="fused", config=off, progress=False, out_dir=tmp_path / "fused")


def test_check_extrinsics_cli_reports_the_pitch_error_and_exits_3_and_names_missing_depth(tmp_path, capsys):
    d = write_toy_extract(tmp_path / "toy", num_frames=6)
    assert cli_main(["check-extrinsics", str(d)]) == 1  # no depth_pred/ yet: one line naming what to run
    assert "predict-depth" in capsys.readouterr().err
    assert cli_main(["check-extrinsics", str(d), "--depth", "gt", "--json", str(tmp_path / "ok.json")]) == 0
    assert "agrees" in capsys.readouterr().out
    _miscalibrate(d, -1.0)  # recorded 1 degree less down than the camera looks
    assert cli_main(["check-extrinsics", str(d), "--depth", "gt", "--json", str(tmp_path / "bad.json")]) == 3
    out = capsys.readouterr().out
    rep = json.loads((tmp_path / "bad.json").read_text())
    assert rep["wrong"] and rep["pitch_correction_deg"] == pytest.approx(1.0, abs=0.05) and "--T-base-cam '" in out
    assert cli_main(["check-extrinsics", str(d), "--depth", "gt", "--tolerance-deg", "2"]) == 0
