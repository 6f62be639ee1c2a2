"""The validation curve of a run: val rows every K steps, best.pt, curve.png, early stopping, resume keeps the best,
a pseudolabel run selects on pseudolabels only, the curve drawing, the CLI."""

import json
import shutil

import cv2
import numpy as np
import pytest
import yaml

from skyeye_core.data.extract import Extract
from skyeye_core.data.files import read_label_png, write_label_png
from skyeye_core.errors import InputError
from skyeye_core.evaluate import BevMetrics
from skyeye_core.model.checkpoint import load_checkpoint, read_checkpoint
from skyeye_core.train import train
from skyeye_core.train.curve import CURVE_WH, plot_curves, read_metrics
from skyeye_core.train.curve import main as curve_main
from skyeye_core.train.tracker import ValTracker
from skyeye_core.train.validate import ValSet, selection_labels, spread_frames
from skyeye_ros.cli import main
from tests.core.train.train_fixtures import TINY_GRID, TINY_TRAIN

VAL = dict(TINY_TRAIN, val_frames=4)


def _rows(run):
    return [json.loads(ln) for ln in (run / "metrics.jsonl").read_text().splitlines() if ln.strip()]


def _val_rows(run):
    return [r for r in _rows(run) if r.get("split") == "val"]


def _png_wh(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return img.shape[1], img.shape[0]


def test_val_rows_every_k_steps_best_pt_and_curve(tiny_extract, tiny_profile, tmp_path):
    run = tmp_path / "r"
    out = train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=run,
                overrides=dict(VAL, steps=4, val_every=2), val=[tiny_extract], progress=False)
    rows = _val_rows(run)
    # step 2 in the run; step 4 (the end): last.pt before and after precise BN + logit adjustment
    assert [(r["step"], r.get("finalised")) for r in rows] == [(2, None), (4, False), (4, True)]
    r = rows[0]
    assert r["samples"] == 2 * VAL["batch_size"] and r["labels"] == "pseudo" and r["frames"] == 4
    assert set(r["per_class"]) == {"road", "sidewalk", "building", "terrain", "person", "two_wheeler", "car", "truck"}
    assert "miou_gt" in r and r["wall_s"] > 0  # the fixture extract has bev_gt/: logged, not selecting
    # the loss rows carry samples too (the curve's x axis)
    assert all(x["samples"] == x["step"] * VAL["batch_size"] for x in _rows(run) if "loss" in x)
    best_rows = [x for x in rows if x["best"]]
    best = read_checkpoint(run / "best.pt")[2]["best"]
    assert best["step"] == best_rows[-1]["step"] and best["miou"] == max(x["miou"] for x in rows)
    assert best["labels"] == "pseudo" and out["val"]["best_miou"] == best["miou"]
    assert out["final_val"] == {"before": rows[1]["miou"], "after": rows[2]["miou"]}
    load_checkpoint(run / "best.pt")  # the project format, loadable like last.pt
    assert _png_wh(run / "curve.png") == CURVE_WH
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["val"] == {"dirs": [str(tiny_extract)], "labels": "pseudo", "frames": 4}
    assert not [p for p in run.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_a_pseudolabel_run_selects_on_pseudolabels_never_on_bev_gt(tiny_extract, tmp_path, monkeypatch):
    val = tmp_path / "val"
    shutil.copytree(tiny_extract, val)
    for f in (val / "bev_gt").glob("*.png"):  # a BEV GT that disagrees with the pseudolabels: road everywhere
        write_label_png(f, np.zeros_like(read_label_png(f)))
    TERRAIN = 3

    class Constant:  # predicts terrain everywhere
        def __init__(self, net, name="", device="cpu"):
            pass

        def predict(self, rgb, K):
            return np.full(TINY_GRID.bev_shape_zx, TERRAIN, np.uint8)

    import skyeye_core.train.validate as validate

    monkeypatch.setattr(validate, "TorchBevPredictor", Constant)
    vs = ValSet([val], selection_labels("explicit", "pseudo", "auto"), 5, TINY_GRID)
    ex = Extract(val)
    expect = BevMetrics()
    for fr in vs.frames:
        expect.update(np.full(TINY_GRID.bev_shape_zx, TERRAIN, np.uint8), ex.pseudolabel(fr.index))

    class Net:
        training = True

        def train(self, mode=True):
            self.training = mode

    net = Net()
    res = vs.run(net)
    assert res["labels"] == "pseudo" and res["miou"] == expect.result()["miou"] > 0
    assert res["miou_gt"] == 0.0  # the same predictions against the road-only GT
    assert net.training  # the mode is restored
    assert len(vs) == 5 and len({fr.index for fr in vs.frames}) == 5
    # no fallback onto bev_gt/ when the val extract has no pseudolabels
    shutil.rmtree(val / "pseudolabels")
    with pytest.raises(InputError, match="no pseudolabels/.*skyeye pseudolabel"):
        ValSet([val], "pseudo", 5, TINY_GRID)
    with pytest.raises(InputError, match="may not be selected on bev_gt"):
        selection_labels("explicit", "pseudo", "gt")
    assert selection_labels("explicit", "gt", "auto") == "gt" and selection_labels("implicit", None, "gt") == "fv"
    assert [a.tolist() for a in spread_frames([10, 30, 0], 8)] == [[0, 9], [0, 6, 12, 17, 23, 29], []]
    assert [a.tolist() for a in spread_frames([3], 8)] == [[0, 1, 2]]


def test_early_stop_with_a_model_that_cannot_improve(tiny_extract, tiny_profile, tmp_path):
    run = tmp_path / "r"
    over = dict(VAL, steps=10, lr=0.0, lr_explicit=0.0, val_every=1, early_stop_patience=2, early_stop_min_delta=50.0,
                checkpoint_every=100)
    out = train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=run, labels="gt", overrides=over,
                val=[tiny_extract], progress=False)
    ev = [r for r in _rows(run) if r.get("event") == "early_stop"]
    assert len(ev) == 1 and ev[0]["step"] == 3 and ev[0]["best_step"] == 1 and ev[0]["labels"] == "gt"
    assert out["early_stop"]["step"] == 3 and out["step"] == 3 and not out["complete"]
    assert [r["step"] for r in _val_rows(run) if "finalised" not in r] == [1, 2, 3]
    assert "miou_gt" not in _val_rows(run)[0]  # selection on GT already
    extra = read_checkpoint(run / "last.pt")[2]
    assert extra["step"] == 3 and extra["early_stopped"]["best_step"] == 1 and extra["logit_adjusted"]  # finalised
    with pytest.raises(InputError, match="stopped early at step 3.*--init"):
        train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=run, labels="gt", overrides=over,
              resume=True, progress=False)


def test_resume_keeps_the_best_and_the_early_stop_count(tiny_extract, tiny_profile, tmp_path, monkeypatch):
    scores = [30.0, 10.0, 20.0, 25.0, 29.0]  # steps 1, 2 | resume: 3 (stops), last.pt before / after finalising

    def scripted(self, net, device="cpu"):
        return {"miou": scores.pop(0), "per_class": {}, "labels": self.labels, "frames": len(self.frames), "val_s": 0.0}

    monkeypatch.setattr(ValSet, "run", scripted)
    run = tmp_path / "r"
    over = dict(VAL, steps=6, val_every=1, early_stop_patience=2, checkpoint_every=100)
    first = train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=run,
                  overrides=dict(over, stop_at_step=2), val=[tiny_extract], progress=False)
    assert first["val"]["best_step"] == 1 and first["early_stop"] is None and first["final_val"] is None
    # resume without --val (the run's own) and with another val_frames (a resume-free field)
    rest = train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=run,
                 overrides=dict(over, val_frames=3), resume=True, progress=False)
    assert rest["early_stop"]["step"] == 3  # 2 validations without improvement across the two sessions
    assert rest["val"]["best_step"] == 1 and rest["final_val"] == {"before": 25.0, "after": 29.0}
    assert read_checkpoint(run / "best.pt")[2]["best"] == {"step": 1, "miou": 30.0, "labels": "pseudo"}
    assert [r["miou"] for r in _val_rows(run)] == [30.0, 10.0, 20.0, 25.0, 29.0] and not scores
    # a checkpoint without val_state: the count and best come back from the kept metrics rows
    t = ValTracker(tmp_path / "nothing", patience=2, min_delta=0.0, write=False)
    t.restore(None, [{"split": "val", "step": 1, "miou": 30.0}, {"split": "val", "step": 2, "miou": 10.0},
                     {"step": 2, "loss": 1.0}, {"split": "val", "step": 2, "miou": 99.0, "finalised": True}])
    assert (t.best_step, t.best_miou, t.bad) == (1, 30.0, 1)


def test_resume_from_before_the_best_pt_replays_that_validation_as_the_best(tmp_path, monkeypatch):
    # stopped after best.pt at step 750 but before the next last.pt (step 700): the resumed run validates step 750
    # again with the same weights; that is the best, not a validation without improvement
    import skyeye_core.train.tracker as tracker

    saved = {}
    monkeypatch.setattr(tracker, "save_checkpoint", lambda path, net, extra: saved.update({str(path): extra}))
    monkeypatch.setattr(tracker, "read_checkpoint", lambda path: (None, {}, saved[str(path)]))
    monkeypatch.setattr(ValTracker, "draw", lambda self, path: None)
    run = tmp_path / "r"
    run.mkdir()
    (run / "best.pt").write_bytes(b"")  # restore looks for the file
    book = type("Book", (), {"log": lambda self, row, tb_prefix="": None, "path": run / "metrics.jsonl"})()
    writer = ValTracker(run, patience=2, min_delta=0.0)
    for step, miou in ((250, 40.0), (500, 43.0), (750, 44.5)):
        writer.record({"step": step, "miou": miou, "labels": "pseudo"}, None, {}, book)
    t = ValTracker(run, patience=2, min_delta=0.0)
    t.restore({"best_miou": 43.0, "best_step": 500, "bad": 0}, [])  # last.pt of step 700
    assert (t.best_step, t.best_miou) == (750, 44.5)
    assert t.record({"step": 750, "miou": 44.5, "labels": "pseudo"}, None, {}, book) is True
    assert t.bad == 0 and saved[str(run / "best.pt")]["best"]["step"] == 750
    assert t.record({"step": 1000, "miou": 44.5, "labels": "pseudo"}, None, {}, book) is False
    assert t.bad == 1  # a later equal score is a validation without improvement
    # without the fix's replay the step-750 row would have counted as bad: check the counter moves otherwise
    u = ValTracker(run, patience=2, min_delta=0.0)
    u.restore({"best_miou": 44.5, "best_step": 750, "bad": 0}, [])  # last.pt written after best.pt: no replay
    assert u.record({"step": 1000, "miou": 44.5, "labels": "pseudo"}, None, {}, book) is False and u.bad == 1


def test_implicit_validation_scores_fv_labels_through_the_cli(tiny_extract, tiny_profile, tmp_path, capsys):
    run = tmp_path / "s1"
    rc = main(["train", str(tiny_extract), "--stage", "implicit", "--profile", str(tiny_profile), "--out", str(run),
               "--steps", "2", "--val", str(tiny_extract), "--val-every", "1", "--val-frames", "3", "--no-progress",
               "--set", "num_threads=1", "precision=fp32", "batch_size=2", "fv_loss_stride=2"])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 0 and summary["val"]["labels"] == "fv"
    rows = _val_rows(run)
    assert [r["step"] for r in rows if "finalised" not in r] == [1] and len(rows) == 3
    assert len(rows[0]["per_class"]) == 10 and "sky" in rows[0]["per_class"] and 0 <= rows[0]["miou"] <= 100


def test_curves_of_two_runs_in_one_picture(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    a.write_text("".join(json.dumps(r) + "\n" for r in [
        {"step": 10, "samples": 40, "loss": 3.0}, {"step": 20, "samples": 80, "loss": 2.0},
        {"step": 20, "samples": 80, "split": "val", "miou": 20.0, "miou_gt": 15.0, "labels": "pseudo", "best": True},
        {"step": 40, "samples": 160, "loss": 1.5},
        {"step": 40, "samples": 160, "split": "val", "miou": 30.0, "labels": "pseudo", "best": True},
        {"step": 40, "samples": 160, "split": "val", "miou": 31.0, "labels": "pseudo", "finalised": True, "best": True}]))
    b.write_text("".join(json.dumps(r) + "\n" for r in [  # an older file: no samples, no best marks
        {"step": 10, "loss": 4.0}, {"step": 20, "split": "val", "miou": 5.0}, {"step": 30, "split": "val", "miou": 9.0}]))
    da = read_metrics(a)
    assert da["x"] == "samples" and da["best"] == (160.0, 31.0) and da["labels"] == "pseudo"
    assert read_metrics(b)["x"] == "step" and read_metrics(b)["best"] == (30.0, 9.0)
    out = plot_curves([("pretrained", a), ("scratch", b)], tmp_path / "c.png", size_wh=(800, 600))
    assert _png_wh(out) == (800, 600)
    img = cv2.imread(str(out))
    blue, orange = np.array([180, 100, 30]), np.array([30, 120, 230])  # the first two run colours (BGR)
    for colour in (blue, orange):
        hit = np.all(np.abs(img.astype(int) - colour) < 10, axis=2)
        assert hit[:300].sum() > 20 and hit[300:].sum() > 20  # drawn in both panels
    assert curve_main([f"x={a}", str(tmp_path / "d.png")]) == 0 and _png_wh(tmp_path / "d.png") == CURVE_WH
    assert curve_main([str(tmp_path / "missing.jsonl"), str(tmp_path / "e.png")]) == 1
    assert not (tmp_path / "e.png").exists()


def test_validation_runs_the_3d_refinement_in_fp32_and_restores_bf16(tiny_profile):
    import torch

    from skyeye_core.model.config import load_profile
    from skyeye_core.model.skyeye import SkyEyeNet
    from skyeye_core.train.runtime import autocast_refine
    from skyeye_core.train.validate import _fp32

    net = SkyEyeNet(load_profile(str(tiny_profile)))
    autocast_refine(net, torch.device("cpu"))  # what a bf16_3d run does
    bf16 = net.refine.forward
    with _fp32(net):
        assert "forward" not in net.refine.__dict__  # the class's fp32 forward
    assert net.refine.forward is bf16
