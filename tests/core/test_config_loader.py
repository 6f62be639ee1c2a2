"""skyeye_core.config: the one loader (unknown keys, modes, nested overrides) and the configs F owns."""

import enum
from dataclasses import dataclass, field
from typing import Literal

import pytest

from skyeye_core.config import ConfigError, config_from_dict, config_to_dict, load_config, replace_config
from skyeye_core.data import ExtractConfig
from skyeye_core.geometry import LITE_GRID, GridSpec
from skyeye_core.sim.config import SimConfig


class Color(enum.Enum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True)
class Inner:
    mode: Literal["a", "b"] = "a"
    n: int = 1


@dataclass(frozen=True)
class Outer:
    inner: Inner = field(default_factory=Inner)
    color: Color = Color.RED
    scale: float = 1.0


def test_literal_and_enum_modes_are_checked_with_the_key_path(tmp_path):
    y = tmp_path / "c.yaml"
    y.write_text("inner:\n  mode: c\n")
    with pytest.raises(ConfigError, match=r"c\.yaml\.inner\.mode: expected one of \['a', 'b'\], got 'c'"):
        load_config(Outer, y)
    with pytest.raises(ConfigError, match=r"\.color: expected one of \['red', 'blue'\]"):
        config_from_dict(Outer, {"color": "green"})
    cfg = config_from_dict(Outer, {"color": "blue", "inner": {"mode": "b"}})
    assert cfg.color is Color.BLUE and cfg.inner.mode == "b"
    assert config_to_dict(cfg) == {"inner": {"mode": "b", "n": 1}, "color": "blue", "scale": 1.0}


def test_bool_is_not_a_number():
    with pytest.raises(ConfigError, match=r"\.n: expected int, got True"):
        config_from_dict(Outer, {"inner": {"n": True}})


def test_nested_override_keeps_other_fields_and_names_an_unknown_key():
    cfg = replace_config(Outer(inner=Inner(n=5)), {"inner": {"mode": "b"}})
    assert cfg.inner == Inner("b", 5)
    with pytest.raises(ConfigError, match=r"inner: unknown key 'nn'"):
        replace_config(Outer(), {"inner": {"nn": 2}})


def test_extract_config_rejects_unknown_key_and_bad_mode(tmp_path):
    y = tmp_path / "extract.yaml"
    y.write_text("every: 2\nwindows:\n  pseudolabel_after: 10\n")
    cfg = load_config(ExtractConfig, y)
    assert cfg.every == 2 and cfg.windows.pseudolabel_after == 10 and cfg.windows.pseudolabel_before == 5
    y.write_text("evry: 2\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['evry'\]"):
        load_config(ExtractConfig, y)
    y.write_text("intrinsics_from: Q\n")
    with pytest.raises(ConfigError, match=r"extract\.yaml\.intrinsics_from: expected one of \['P', 'K'\]"):
        load_config(ExtractConfig, y)
    y.write_text("grid: huge\n")
    with pytest.raises(ConfigError, match=r"extract\.yaml\.grid: expected one of \['paper', 'lite'\]"):
        load_config(ExtractConfig, y)
    y.write_text("windows:\n  pseudolabel_beforе: 1\n")  # a Cyrillic e
    with pytest.raises(ConfigError, match=r"extract\.yaml\.windows: unknown key"):
        load_config(ExtractConfig, y)


def test_sim_config_rejects_unknown_nested_key(tmp_path):
    y = tmp_path / "sim.yaml"
    y.write_text("drive:\n  rate_hz: 5\n")
    assert load_config(SimConfig, y).drive.rate_hz == 5.0
    y.write_text("drive:\n  rate: 5\n")
    with pytest.raises(ConfigError, match=r"sim\.yaml\.drive: unknown key\(s\) \['rate'\]"):
        load_config(SimConfig, y)


def test_grid_spec_from_dict_goes_through_the_loader():
    assert GridSpec.from_dict(LITE_GRID.to_dict()) == LITE_GRID
    with pytest.raises(ConfigError, match=r"GridSpec: unknown key\(s\) \['voxel'\]"):
        GridSpec.from_dict({**LITE_GRID.to_dict(), "voxel": 1.0})
