"""benchmarks/paper_tables.py --manifest: manifest checks, rows without a model, the rendered Tables 1-3."""

import importlib
import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def mf():
    sys.path.insert(0, str(REPO / "benchmarks"))
    return importlib.import_module("paper_tables_manifest")


def _result(miou: float, car: float) -> dict:
    names = ("road", "sidewalk", "building", "terrain", "person", "two_wheeler", "car", "truck")
    per = {n: 0.0 for n in names} | {"car": car}
    return {"miou": miou, "miou_present": miou, "per_class": per, "present": {n: True for n in names},
            "frames": 4, "cells": 100, "model_sha256": "ab" * 32}


def test_manifest_errors_name_the_file_and_the_key(mf, tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("test: [/x]\ntable9: {}\n")
    with pytest.raises(mf.ManifestError, match=r"m\.yaml: unknown key 'table9'"):
        mf.load_manifest(p)
    p.write_text("test: [/x]\ntable2: {percents: [1], runs: {skyeye_5: {model: a.onnx}}}\n")
    with pytest.raises(mf.ManifestError, match=r"table2\.runs\.skyeye_5: unknown row"):
        mf.load_manifest(p)
    p.write_text("test: [/x]\ntable3: {no_accum: {model: a.onnx, epochs: 3}}\n")
    with pytest.raises(mf.ManifestError, match=r"table3\.no_accum: unknown key 'epochs'"):
        mf.load_manifest(p)
    p.write_text("table1: {}\n")
    with pytest.raises(mf.ManifestError, match="key 'test'"):
        mf.load_manifest(p)


def test_shipped_manifest_loads(mf):
    m = mf.load_manifest(REPO / "benchmarks" / "configs" / "paper_tables_wave3.yaml")
    assert set(m["table1"]) == {"ipm", "supervised", "skyeye"}
    assert len(m["table2"]["runs"]) == 3 * len(m["table2"]["percents"])  # every Table 2 cell named
    assert set(m["table3"]) == set(mf.TABLE3_KEYS)


def test_rows_without_a_model_are_not_run_and_nothing_is_scored(mf, tmp_path, monkeypatch):
    test_dir = tmp_path / "test"
    test_dir.mkdir()
    p = tmp_path / "m.yaml"
    p.write_text(f"test: [{test_dir}]\ntable3: {{no_accum: {{model: {tmp_path / 'absent.pt'}}}}}\n")
    out = tmp_path / "res.json"
    assert mf.collect(str(p), tmp_path / "work", out) == 0
    res = json.loads(out.read_text())
    assert res["rows"]["table3.no_accum"]["eval"] is None
    assert "| w/o accumulation (t0 alone) | not run | not run | 23.26 |" in out.with_suffix(".md").read_text()
    p.write_text(f"test: [{tmp_path / 'nope'}]\n")
    assert mf.collect(str(p), tmp_path / "work", out) == 2  # a missing test extract: error, exit 2


def test_rendered_tables_put_each_score_in_its_cell(mf):
    from paper_tables_report import render_manifest

    spec = {"model": "m.onnx", "labels": "pseudo", "command": "benchmarks/table2_fraction.sh 10 1500 150"}
    results = {
        "command": "python benchmarks/paper_tables.py --manifest m.yaml", "machine": "x", "date": "d",
        "load_average_start": [0.5], "load_average_end": [0.6], "every": 1,
        "manifest": {"test": ["/t"], "profile": "lite", "table1": {"skyeye": spec},
                     "table2": {"percents": [1.0, 10.0], "train": "towns 11-14",
                                "runs": {"skyeye_10": spec, "skyeye_noimpl_10": spec}},
                     "table3": {"full": spec, "ipm": spec}},
        "rows": {"table1.skyeye": {"spec": spec, "eval": _result(32.0, 28.0)},
                 "table2.skyeye_10": {"spec": spec, "eval": _result(25.0, 10.0)},
                 "table2.skyeye_noimpl_10": {"spec": spec, "eval": _result(21.5, 9.0)},
                 "table3.full": {"spec": spec, "eval": _result(25.0, 10.0)},
                 "table3.ipm": {"spec": spec, "eval": _result(19.25, 3.5)}},
    }
    md = render_manifest(results)
    assert "| SkyEye | not run | 25.00 |" in md  # Table 2: 1 % not run, 10 % scored
    assert "| SkyEye* (no implicit) | not run | 21.50 |" in md
    assert "10 %: +3.50 pp" in md
    assert "| IPM instead of depth | 19.25 | 3.50 | 25.57 |" in md
    assert "| SkyEye (no BEV GT) | no |" in md  # Table 1 row with its GT? column


def test_seed_repeats_are_checked_and_rendered_beside_their_cell(mf, tmp_path):
    from paper_tables_report import render_manifest

    p = tmp_path / "m.yaml"
    p.write_text("test: [/x]\ntable2: {percents: [1], repeats: {skyeye_10_seed1: {model: a.pt}}}\n")
    with pytest.raises(mf.ManifestError, match=r"table2\.repeats\.skyeye_10_seed1: unknown row"):  # no 10 % column
        mf.load_manifest(p)
    p.write_text("test: [/x]\ntable2: {percents: [1], repeats: {skyeye_1_seedx: {model: a.pt}}}\n")
    with pytest.raises(mf.ManifestError, match=r"skyeye_1_seedx: unknown row"):
        mf.load_manifest(p)
    for bad in ("skyeye_1_seed0", "skyeye_1_seed01", "skyeye_1_seed\u0663"):  # seed 0 is the cell; 01 aliases 1
        p.write_text(f"test: [/x]\ntable2: {{percents: [1], repeats: {{{bad}: {{model: a.pt}}}}}}\n", encoding="utf-8")
        with pytest.raises(mf.ManifestError, match="unknown row"):
            mf.load_manifest(p)
    p.write_text("test: [/x]\ntable2: {percents: [1], extra: 3}\n")
    with pytest.raises(mf.ManifestError, match=r"table2: unknown key 'extra'"):
        mf.load_manifest(p)
    p.write_text("test: [/x]\ntable2: {percents: [1], repeats: {skyeye_1_seed1: {model: a.pt}, "
                 "skyeye_noimpl_1_seed1: {model: b.pt}}}\n")
    assert set(mf.load_manifest(p)["table2"]["repeats"]) == {"skyeye_1_seed1", "skyeye_noimpl_1_seed1"}

    spec = {"model": "m.pt", "labels": "pseudo"}
    t2 = {"percents": [1.0], "train": "towns 11-14", "runs": {"skyeye_1": spec, "skyeye_noimpl_1": spec},
          "repeats": {"skyeye_1_seed1": spec, "skyeye_noimpl_1_seed1": spec}}
    results = {
        "command": "c", "machine": "x", "date": "d", "load_average_start": [0.5], "load_average_end": [0.6],
        "every": 1, "manifest": {"test": ["/t"], "profile": "lite", "table1": {}, "table2": t2, "table3": {}},
        "rows": {"table2.skyeye_1": {"spec": spec, "eval": _result(19.0, 1.0)},
                 "table2.skyeye_noimpl_1": {"spec": spec, "eval": _result(16.0, 1.0)},
                 "table2.skyeye_1_seed1": {"spec": spec, "eval": _result(18.0, 1.0)},
                 "table2.skyeye_noimpl_1_seed1": {"spec": spec, "eval": _result(17.0, 1.0)}},
    }
    md = render_manifest(results)
    assert "| SkyEye | 1 | 19.00 | 18.00 | 18.50 |" in md
    assert "| SkyEye* (no implicit) | 1 | 16.00 | 17.00 | 16.50 |" in md
    assert "1 %: seed 0 +3.00, seed 1 +1.00 (mean +2.00 pp)" in md


def test_an_unfinished_run_is_not_scored(mf, tmp_path):
    """A best.pt beside a last.pt that is neither complete nor early-stopped is a run in progress: not scored."""
    from dataclasses import replace

    from skyeye_core.model.checkpoint import save_checkpoint
    from skyeye_core.model.config import load_profile
    from skyeye_core.model.skyeye import SkyEyeNet

    cfg = load_profile("lite")
    net = SkyEyeNet(replace(cfg, encoder=replace(cfg.encoder, backbone_weights=None)))
    run = tmp_path / "run"
    run.mkdir()
    save_checkpoint(run / "best.pt", net, {"step": 600})
    assert mf.unfinished_run(run / "best.pt") is None  # no last.pt beside it: a plain model file
    save_checkpoint(run / "last.pt", net, {"step": 630, "total_steps": 1500, "complete": False})
    assert "step 630 of 1500" in mf.unfinished_run(run / "best.pt")
    assert mf.score("table3", "ipm", {"model": str(run / "best.pt")}, {"test": ["/t"], "profile": "lite"},
                    tmp_path / "work", 1, 1) is None  # not scored (the test extract does not even exist)
    save_checkpoint(run / "last.pt", net, {"step": 900, "total_steps": 1500, "complete": False,
                                           "early_stopped": {"step": 900}})
    assert mf.unfinished_run(run / "best.pt") is None
    save_checkpoint(run / "last.pt", net, {"step": 1500, "total_steps": 1500, "complete": True})
    assert mf.unfinished_run(run / "best.pt") is None
    assert mf.unfinished_run(run / "last.pt") is None  # only best.pt is judged by its run's last.pt
