"""Pseudolabel config: the shipped profile equals the defaults; unknown keys and impossible values are errors."""

import pytest

from skyeye_core.config import ConfigError
from skyeye_core.pseudolabels.config import PseudolabelConfig, default_profile_path, load_pseudolabel_config


def test_shipped_profile_spells_out_the_defaults():
    assert load_pseudolabel_config(default_profile_path()) == PseudolabelConfig()
    cfg = PseudolabelConfig()
    assert (cfg.depth, cfg.max_depth_m, cfg.geometric.raised_height_m) == ("geometric", 40.0, 0.15)
    assert cfg.dynamic.person.eps_m == 0.3 and cfg.dynamic.car.length_m == (3.5, 5.5)


def test_unknown_key_is_an_error_naming_the_file(tmp_path):
    p = tmp_path / "pl.yaml"
    p.write_text("max_depth_m: 30\nmax_dpth_m: 30\n")
    with pytest.raises(ConfigError, match=r"pl.yaml.*max_dpth_m"):
        load_pseudolabel_config(p)
    p.write_text("dynamic:\n  car: {eps: 0.5}\n")
    with pytest.raises(ConfigError, match="eps"):
        load_pseudolabel_config(p)


@pytest.mark.parametrize(
    "yaml_text",
    [
        "max_depth_m: -1",
        "min_depth_m: 50\nmax_depth_m: 40",
        "dynamic_mode: boxes",
        "lift: lidar",
        "static_priority: [road, building]",
        "closing_kernel_cells: 0",
        "ransac_min_points: 4",
        "dynamic:\n  car: {length_m: [5.5, 3.5]}",
        "dynamic:\n  person: {eps_m: 0}",
        "voxel_m: 0",
        "depth: lidar",
        "geometric: {raised_height_m: -0.1}",
        "fused: {agree_rel: -1}",
        "ground_tolerance_m: .nan",
        "box_percentile: 50",
        "fused: {shape_classes: [road]}",
    ],
)
def test_impossible_values_are_rejected(tmp_path, yaml_text):
    p = tmp_path / "pl.yaml"
    p.write_text(yaml_text + "\n")
    with pytest.raises(ConfigError):
        load_pseudolabel_config(p)


def test_the_window_is_not_a_pseudolabel_setting(tmp_path):
    p = tmp_path / "pl.yaml"
    p.write_text("window_past: 2\n")
    with pytest.raises(ConfigError, match="pseudolabel-window"):
        load_pseudolabel_config(p)
    with pytest.raises(ConfigError, match="windows.json"):
        load_pseudolabel_config(None, {"window_future": 3})


def test_overrides():
    cfg = load_pseudolabel_config(None, {"accumulate": False, "dynamic_mode": "points"})
    assert not cfg.accumulate and cfg.dynamic_mode == "points"
    with pytest.raises(ConfigError):
        load_pseudolabel_config(None, {"nope": 1})
