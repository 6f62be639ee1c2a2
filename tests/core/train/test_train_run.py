"""skyeye train end to end on a tiny simulated drive: loss goes down in both stages, exact resume,
--percent subsets, export of the result, bad input, the CLI."""

import json
import shutil

import numpy as np
import pytest
import torch
import yaml

from skyeye_core.errors import InputError
from skyeye_core.model.checkpoint import load_checkpoint, read_checkpoint
from skyeye_core.train import train
from skyeye_ros.cli import main
from tests.core.train.train_fixtures import TINY_TRAIN

# the same two samples every step: loss must fall
OVERFIT = dict(TINY_TRAIN, flip=False, brightness=0.0, contrast=0.0, saturation=0.0, lr=0.05, lr_explicit=0.05,
               milestones=[0.99], gammas=[1.0])


def _losses(run):
    return [json.loads(line)["loss"] for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_both_stages_lower_the_loss_and_the_result_exports(tiny_extract, tiny_profile, tmp_path):
    r1 = train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=tmp_path / "s1",
               overrides=dict(OVERFIT, steps=9, implicit_offsets_per_step=0), progress=False)
    l1 = _losses(tmp_path / "s1")
    assert r1["steps"] == 9 and r1["samples"] == 18 and len(l1) == 9
    assert sum(l1[-3:]) < 0.85 * sum(l1[:3]), l1  # 6 windows: 3 different batches, each seen 3 times
    ck = read_checkpoint(tmp_path / "s1" / "last.pt")
    assert ck[2]["stage"] == "implicit" and ck[2]["step"] == 9 and ck[2]["complete"]
    assert set(ck[2]) >= {"config", "optimizer", "scheduler", "rng", "step", "epoch"}
    assert (tmp_path / "s1" / "config.yaml").is_file() and sorted(p.name for p in (tmp_path / "s1").glob("step_*.pt"))[-1] == "step_000009.pt"
    # stage 2 from stage 1, 2 frames (percent) = the same batch every step
    r2 = train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=tmp_path / "s2",
               init=tmp_path / "s1" / "last.pt", percent=12.5, overrides=dict(OVERFIT, steps=8), progress=False)
    l2 = _losses(tmp_path / "s2")
    assert sum(l2[-2:]) < 0.8 * sum(l2[:2]), l2
    sub = json.loads((tmp_path / "s2" / "subset.json").read_text())
    assert sub["percent"] == 12.5 and sub["count"] == 2 and r2["final_loss"] == pytest.approx(l2[-1])
    # the implicit stage moved the encoder; stage 2 started from it
    net1, _ = load_checkpoint(tmp_path / "s1" / "last.pt")
    net2, _ = load_checkpoint(tmp_path / "s2" / "last.pt")
    assert not torch.equal(net1.bev_head.classifier.weight, net2.bev_head.classifier.weight)
    # what `skyeye export RUN/last.pt` runs: load_checkpoint + the export graph (the ONNX conversion
    # itself is tests/core/export's; a 30-60 s dynamo export is too slow for this file)
    from skyeye_core.export.onnx_export import BevExportGraph

    with torch.no_grad():
        cls, conf = BevExportGraph(net2.eval())(torch.zeros(1, 96, 192, 3, dtype=torch.uint8),
                                                torch.tensor([[[100.0, 0, 95.5], [0, 100.0, 47.5], [0, 0, 1]]]))
    assert cls.shape == (1, *net2.grid.bev_shape_zx) and cls.dtype == torch.uint8 and torch.isfinite(conf).all()


@pytest.mark.parametrize("precision", ["fp32", "bf16_3d"])
def test_resume_after_an_interruption_reproduces_the_uninterrupted_weights(tiny_extract, tiny_profile, tmp_path,
                                                                           precision):
    over = dict(TINY_TRAIN, steps=4, implicit_offsets_per_step=3, precision=precision)
    train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=tmp_path / "full", overrides=over,
          progress=False)
    part = train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=tmp_path / "cut",
                 overrides=dict(over, stop_at_step=2), progress=False)
    assert part["steps"] == 2 and not part["complete"]
    with pytest.raises(InputError, match="pass --resume"):
        train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=tmp_path / "cut", overrides=over,
              progress=False)
    rest = train([tiny_extract], stage="implicit", profile=str(tiny_profile), out=tmp_path / "cut", overrides=over,
                 resume=True, progress=False)
    assert rest["steps"] == 2 and rest["complete"]
    a, _ = load_checkpoint(tmp_path / "full" / "last.pt")
    b, _ = load_checkpoint(tmp_path / "cut" / "last.pt")
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(va, vb), k
    sa = read_checkpoint(tmp_path / "full" / "last.pt")[2]["optimizer"]["state"]
    sb = read_checkpoint(tmp_path / "cut" / "last.pt")[2]["optimizer"]["state"]
    assert all(torch.equal(sa[i]["momentum_buffer"], sb[i]["momentum_buffer"]) for i in sa)
    assert _losses(tmp_path / "full") == _losses(tmp_path / "cut")
    assert not list((tmp_path / "cut").glob(".*tmp"))


def test_bad_input_is_one_clear_error(tiny_extract, tiny_profile, tmp_path):
    prof = str(tiny_profile)
    over = dict(TINY_TRAIN, steps=1)
    bare = tmp_path / "bare"
    shutil.copytree(tiny_extract, bare, ignore=shutil.ignore_patterns("pseudolabels", "bev_gt"))
    with pytest.raises(InputError, match="skyeye pseudolabel"):
        train([bare], stage="explicit", profile=prof, out=tmp_path / "r1", overrides=over)
    with pytest.raises(InputError, match="no bev_gt/"):
        train([bare], stage="explicit", profile=prof, out=tmp_path / "r2", labels="gt", overrides=over)
    with pytest.raises(InputError, match="--percent 0"):
        train([tiny_extract], stage="explicit", profile=prof, out=tmp_path / "r3", percent=0, overrides=over)
    short = tmp_path / "short"
    shutil.copytree(tiny_extract, short)
    wj = json.loads((short / "windows.json").read_text())
    for w in wj["windows"]:
        w["implicit"] = []
    (short / "windows.json").write_text(json.dumps(wj))
    with pytest.raises(InputError, match="no complete implicit window.*skyeye extract"):
        train([short], stage="implicit", profile=prof, out=tmp_path / "r4", overrides=over)
    # --init with a checkpoint of another profile
    other = yaml.safe_load(tiny_profile.read_text())
    other["name"] = "tiny2"
    other["lifting"]["conv3d_channels"] = [8, 16]
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(other))
    train([tiny_extract], stage="implicit", profile=str(tmp_path / "other.yaml"), out=tmp_path / "o", overrides=over,
          progress=False)
    with pytest.raises(InputError, match="--init .*profile 'tiny2'.*'tiny' in name, lifting"):
        train([tiny_extract], stage="explicit", profile=prof, out=tmp_path / "r5", init=tmp_path / "o" / "last.pt",
              overrides=over)
    with pytest.raises(InputError, match="nothing to resume"):
        train([tiny_extract], stage="explicit", profile=prof, out=tmp_path / "r6", resume=True, overrides=over)
    # --resume with a profile that changed under the run (same name, another network) is refused by name
    changed = yaml.safe_load(tiny_profile.read_text())
    changed["bev_head"] = {"decoder": [8, 4]}
    (tmp_path / "tiny_changed.yaml").write_text(yaml.safe_dump(changed))
    with pytest.raises(InputError, match=r"another model profile \(bev_head\)"):
        train([tiny_extract], stage="implicit", profile=str(tmp_path / "tiny_changed.yaml"), out=tmp_path / "o",
              resume=True, overrides=over)


def test_cli_trains_the_supervised_reference_and_reports_bad_input(tiny_extract, tiny_profile, tmp_path, capsys):
    rc = main(["train", str(tiny_extract), "--stage", "explicit", "--labels", "gt", "--profile", str(tiny_profile),
               "--out", str(tmp_path / "gt"), "--steps", "2", "--no-progress", "--set", "num_threads=1",
               "precision=fp32", "batch_size=2"])
    out = capsys.readouterr()
    assert rc == 0 and json.loads(out.out.strip().splitlines()[-1])["steps"] == 2
    assert yaml.safe_load((tmp_path / "gt" / "config.yaml").read_text())["labels"] == "gt"
    rc = main(["train", str(tiny_extract), "--stage", "explicit", "--profile", str(tiny_profile), "--out",
               str(tmp_path / "x"), "--percent", "150"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "--percent 150" in err[0]


def test_ctrl_c_keeps_the_last_complete_step_and_resume_finishes(tiny_extract, tiny_profile, tmp_path, monkeypatch):
    import skyeye_core.train.trainer as trainer

    real = trainer.stage_loss
    calls = {"n": 0}

    def interrupted(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(trainer, "stage_loss", interrupted)
    over = dict(TINY_TRAIN, steps=4, checkpoint_every=100)
    with pytest.raises(KeyboardInterrupt):
        train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=tmp_path / "r", overrides=over,
              progress=False)
    assert read_checkpoint(tmp_path / "r" / "last.pt")[2]["step"] == 2
    assert not [p for p in (tmp_path / "r").iterdir() if p.name.startswith(".")]  # no temporary files left
    monkeypatch.setattr(trainer, "stage_loss", real)
    done = train([tiny_extract], stage="explicit", profile=str(tiny_profile), out=tmp_path / "r", overrides=over,
                 resume=True, progress=False)
    assert done["steps"] == 2 and done["complete"]


def test_an_extract_of_another_image_size_is_resized_with_its_intrinsics(tiny_extract):
    from skyeye_core.data.extract import Extract
    from skyeye_core.geometry import resize_intrinsics
    from skyeye_core.train.config import TrainConfig
    from skyeye_core.train.dataset import TrainSamples
    from tests.core.train.train_fixtures import TINY_GRID

    ds = TrainSamples([tiny_extract], "explicit", "gt", (384, 128), TINY_GRID, TrainConfig(flip=False))
    s = ds.load(0)
    ex = Extract(tiny_extract)
    assert s["image"].shape == (128, 384, 3) and s["bev"].shape == TINY_GRID.bev_shape_zx
    np.testing.assert_allclose(s["K"], resize_intrinsics(ex.K, ex.image_wh, (384, 128)))
    item = ds[(0, 0)]
    assert item["image"].shape == (3, 128, 384) and item["bev"].dtype == torch.int64
