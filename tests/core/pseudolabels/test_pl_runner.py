"""skyeye pseudolabel on a toy extract: outputs, report, resume, shards, workers and bad input."""

import json
import shutil

import numpy as np
import pytest
from pl_toy_world import write_toy_extract

from skyeye_core.classes import IGNORE_ID
from skyeye_core.data import Extract
from skyeye_core.data.files import read_label_png
from skyeye_core.errors import InputError
from skyeye_core.geometry import LITE_GRID
from skyeye_core.pseudolabels.runner import pseudolabel
from skyeye_ros.cli import main as cli_main


@pytest.fixture(scope="module")
def toy_dir(tmp_path_factory):
    return write_toy_extract(tmp_path_factory.mktemp("pl") / "toy", num_frames=10)


@pytest.fixture
def toy(toy_dir, tmp_path):
    d = tmp_path / "toy"
    shutil.copytree(toy_dir, d)
    return d


def test_writes_one_valid_png_per_labelled_frame_and_a_report(toy):
    rep = pseudolabel(toy, depth="gt", progress=False)
    ex = Extract(toy)
    for f in ex.frames:
        pic = read_label_png(ex.path("pseudolabels", f.index))
        assert pic.shape == LITE_GRID.bev_shape_zx
        assert set(np.unique(pic).tolist()) <= set(range(8)) | {IGNORE_ID}
    assert ex.pseudolabel(0).shape == LITE_GRID.bev_shape_zx
    on_disk = json.loads((toy / "pseudolabels" / "report.json").read_text())
    assert on_disk["quality"]["iou"] == rep["quality"]["iou"]
    q = rep["quality"]
    assert q["evaluated_frames"] == 10 and 0 < q["coverage"] < 1
    # the toy street is rendered exactly: road and sidewalk are almost perfect, the parked car is found
    assert q["iou"]["road"] > 95 and q["iou"]["sidewalk"] > 95 and q["iou"]["car"] > 50
    assert rep["frames"]["written"] == 10 and rep["timing"]["window_s"]["count"] == 10
    assert (toy / "pseudolabels" / "vis" / "000000.png").is_file()


def test_rerun_resumes_and_other_parameters_need_overwrite(toy, tmp_path):
    pseudolabel(toy, depth="gt", progress=False)
    again = pseudolabel(toy, depth="gt", progress=False)
    assert again["frames"]["resumed"] == 10 and again["frames"]["written"] == 0
    cfg = tmp_path / "pl.yaml"
    cfg.write_text("dynamic_mode: points\n")
    with pytest.raises(InputError, match="--overwrite"):
        pseudolabel(toy, depth="gt", config=cfg, progress=False)
    rep = pseudolabel(toy, depth="gt", config=cfg, overwrite=True, progress=False)
    assert rep["frames"]["written"] == 10 and rep["params"]["config"]["dynamic_mode"] == "points"


def test_missing_depth_is_skipped_counted_and_explained(toy):
    # frame 4 without depth: frames.jsonl lists none (a listed file that is missing is an error: test_offline_faults)
    lines = [json.loads(ln) for ln in (toy / "frames.jsonl").read_text().splitlines()]
    lines[4]["has"]["depth_gt"] = False
    (toy / "frames.jsonl").write_text("".join(json.dumps(d) + "\n" for d in lines))
    (toy / "depth_gt" / "000004.png").unlink()
    rep = pseudolabel(toy, depth="gt", progress=False)
    assert rep["frames"]["skipped_missing_depth"] == 1 and rep["frames"]["missing_depth_frames"] == [4]
    assert "depth" in rep["frames"]["missing_depth_hint"]
    assert not (toy / "pseudolabels" / "000004.png").exists() and (toy / "pseudolabels" / "000005.png").exists()


def test_no_predicted_depth_is_a_clear_error(toy):
    with pytest.raises(InputError, match="predict-depth"):
        pseudolabel(toy, depth="pred", progress=False)
    assert not (toy / "pseudolabels").exists()


def test_extract_without_labels_is_a_clear_error(tmp_path):
    d = write_toy_extract(tmp_path / "nolab", num_frames=3, labelled=False)
    with pytest.raises(InputError, match="FV label"):
        pseudolabel(d, depth="gt", progress=False)


def test_shards_and_workers_give_the_same_pseudolabels(toy, tmp_path):
    pseudolabel(toy, depth="gt", progress=False, out_dir=tmp_path / "one")
    r0 = pseudolabel(toy, depth="gt", progress=False, out_dir=tmp_path / "sh", shard="0/2")
    r1 = pseudolabel(toy, depth="gt", progress=False, out_dir=tmp_path / "sh", shard=(1, 2))
    assert r0["frames"]["targets_this_run"] == 5 and r1["frames"]["targets_this_run"] == 5
    assert (tmp_path / "sh" / "report.shard-1-of-2.json").is_file()
    pseudolabel(toy, depth="gt", progress=False, out_dir=tmp_path / "two", workers=2)
    for i in range(10):
        a = read_label_png(tmp_path / "one" / f"{i:06d}.png")
        assert np.array_equal(a, read_label_png(tmp_path / "sh" / f"{i:06d}.png"))
        assert np.array_equal(a, read_label_png(tmp_path / "two" / f"{i:06d}.png"))


def test_ablation_configs_run(toy, tmp_path):
    for i, over in enumerate(["accumulate: false", "lift: ipm", "dynamic_mode: cluster"]):
        cfg = tmp_path / f"c{i}.yaml"
        cfg.write_text(over + "\n")
        rep = pseudolabel(toy, depth="gt", config=cfg, out_dir=tmp_path / f"o{i}", progress=False)
        assert rep["frames"]["written"] == 10
    # IPM smears the car and facades along their rays but keeps the flat road
    assert rep["quality"]["iou"]["road"] > 90


def test_cli_success_and_one_line_errors(toy, tmp_path, capsys):
    assert cli_main(["pseudolabel", str(toy), "--depth", "gt", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "IoU vs bev_gt" in out and "mIoU" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("max_depth_m: -3\n")
    assert cli_main(["pseudolabel", str(toy), "--depth", "gt", "--config", str(bad), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0]
    assert cli_main(["pseudolabel", str(tmp_path / "nowhere"), "--quiet"]) == 1
    assert "manifest.json" in capsys.readouterr().err
    assert cli_main(["pseudolabel", str(toy), "--shard", "2/2", "--quiet"]) == 1
