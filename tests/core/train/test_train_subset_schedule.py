"""--percent subsets (per scene, seeded, stable), the LR schedule, run lengths and the step sampler."""

from pathlib import Path

import pytest

from skyeye_core.errors import InputError
from skyeye_core.train.config import TrainConfig, load_train_config
from skyeye_core.train.schedule import StepSampler, epochs_for_percent, lr_at, total_steps
from skyeye_core.train.subset import check_percent, draw_subset, load_subset, save_subset

FRAMES = {"a": {0: list(range(0, 100)), 1: list(range(100, 110))}, "b": {0: list(range(7))}}


def test_subset_is_per_scene_seeded_and_stable(tmp_path):
    s = draw_subset(FRAMES, 10.0, seed=0)
    assert [len(s["a"][0]), len(s["a"][1]), len(s["b"][0])] == [10, 1, 1]  # round(10 % of N), at least 1
    assert set(s["a"][1]) <= set(FRAMES["a"][1]) and s["a"][0] == sorted(s["a"][0])
    assert draw_subset(FRAMES, 10.0, seed=0) == s  # stable
    assert draw_subset(FRAMES, 10.0, seed=1) != s  # seeded
    # a scene's draw does not depend on the other extracts given
    assert draw_subset({"a": FRAMES["a"]}, 10.0, seed=0)["a"] == s["a"]
    assert draw_subset(FRAMES, 100.0, seed=3) == {k: {sc: sorted(f) for sc, f in v.items()} for k, v in FRAMES.items()}
    save_subset(tmp_path / "subset.json", s, 10.0, 0)
    assert load_subset(tmp_path / "subset.json", 10.0, 0) == s
    with pytest.raises(InputError, match="subset.json: drawn with --percent 10.0 seed 0"):
        load_subset(tmp_path / "subset.json", 1.0, 0)


@pytest.mark.parametrize("bad", [0, -1, 100.5, float("nan")])
def test_percent_outside_0_100_is_refused(bad):
    with pytest.raises(InputError, match="--percent"):
        check_percent(bad)


def test_multistep_lr_and_paper_epoch_protocol():
    lrs = [lr_at(s, 100, 0.01, (0.75, 0.9), (0.5, 0.2)) for s in (0, 74, 75, 89, 90, 99)]
    assert lrs == pytest.approx([0.01, 0.01, 0.005, 0.005, 0.002, 0.002])
    assert epochs_for_percent(20, 100) == 20 and epochs_for_percent(20, 1) == pytest.approx(100)
    assert epochs_for_percent(20, 0.1) == pytest.approx(300) and 50 < epochs_for_percent(20, 5) < 100
    assert epochs_for_percent(4, 10) == pytest.approx(10)  # lite: 4 epochs at 100 % scale the same way
    cfg = TrainConfig(epochs=2, batch_size=4)
    assert total_steps(cfg, 100, world=1) == 50 and total_steps(cfg, 100, world=2) == 25
    assert total_steps(cfg, 10, world=1, percent=10.0) == 13  # ceil(2 x 50/20 epochs x 10 samples / 4)
    assert total_steps(TrainConfig(steps=7), 100, 1) == 7


def test_step_sampler_is_addressed_by_step_and_splits_ranks():
    full = StepSampler(10, 3, seed=0, start=0, total=8)
    batches = list(full)
    assert len(batches) == 8 and all(len(b) == 3 for b in batches)
    first_epoch = sorted(i for b in batches for i, e in b if e == 0)
    assert first_epoch == list(range(10))  # each epoch is a permutation
    assert list(StepSampler(10, 3, seed=0, start=5, total=8)) == batches[5:]  # resume = same batches
    r0 = StepSampler(10, 3, 0, 0, 4, world=2, rank=0)
    r1 = StepSampler(10, 3, 0, 0, 4, world=2, rank=1)
    assert [r0.batch_at(s) + r1.batch_at(s) for s in range(4)] == [full.batch_at(2 * s) + full.batch_at(2 * s + 1) for s in range(4)]


def test_train_config_checks_modes_and_keys(tmp_path):
    cfg = load_train_config("lite")
    assert cfg.momentum == 0.9 and cfg.weight_decay == 1e-4 and cfg.milestones == (0.75, 0.9)
    assert load_train_config("paper").lr_explicit == 0.001
    with pytest.raises(ValueError, match="precision"):
        load_train_config("lite", overrides={"precision": "fp16"})
    (tmp_path / "t.yaml").write_text("batch_sise: 3\n")
    with pytest.raises(ValueError, match="batch_sise"):
        load_train_config("lite", config=tmp_path / "t.yaml")


def test_a_model_yaml_file_keeps_the_train_defaults_of_the_profile_it_names(tmp_path):
    """A copy of lite.yaml with one field changed (e.g. backbone_weights: none) must train with the lite recipe
    (AdamW, batch 4, no OHEM), not the dataclass defaults (the paper's SGD, batch 3, OHEM 0.25)."""
    from skyeye_core.model.config import load_profile
    from skyeye_core.train.config import train_profile_of

    text = (Path(__file__).resolve().parents[3] / "skyeye_core" / "profiles" / "lite.yaml").read_text()
    assert "backbone_weights: imagenet" in text
    (tmp_path / "lite_scratch.yaml").write_text(text.replace("backbone_weights: imagenet", "backbone_weights: none"))
    model_cfg = load_profile(str(tmp_path / "lite_scratch.yaml"))
    assert train_profile_of(tmp_path / "lite_scratch.yaml", model_cfg.name) == "lite"
    cfg = load_train_config(train_profile_of(tmp_path / "lite_scratch.yaml", model_cfg.name))
    assert (cfg.optimizer, cfg.batch_size, cfg.ohem) == ("adamw", 4, 1.0)
    assert train_profile_of("paper", "paper") == "paper"
    assert train_profile_of(tmp_path / "mine.yaml", "mine") == str(tmp_path / "mine.yaml")
    assert load_train_config("mine").optimizer == "sgd"  # no packaged train file: the dataclass defaults


def test_optimizer_mode_picks_sgd_or_adamw_and_rejects_others():
    import torch

    from skyeye_core.train.config import TrainConfig
    from skyeye_core.train.schedule import make_optimizer

    p = [torch.nn.Parameter(torch.zeros(3))]
    sgd = make_optimizer(p, TrainConfig(optimizer="sgd", momentum=0.9, weight_decay=1e-4), 0.005)
    assert isinstance(sgd, torch.optim.SGD) and sgd.param_groups[0]["momentum"] == 0.9  # the paper, not momentum 0
    adamw = make_optimizer(p, TrainConfig(optimizer="adamw", weight_decay=1e-4), 0.001)
    assert isinstance(adamw, torch.optim.AdamW) and adamw.param_groups[0]["lr"] == 0.001
    assert adamw.param_groups[0]["weight_decay"] == 1e-4
    with pytest.raises(ValueError, match="optimizer"):
        TrainConfig(optimizer="adam")
