"""One source of truth for the window (the extract's windows.json) and the geometric / fused depth sources."""

import json

import numpy as np
import pytest
from pl_toy_world import write_toy_extract

from skyeye_core.data import Extract, WindowConfig
from skyeye_core.data.files import write_depth_npy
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
