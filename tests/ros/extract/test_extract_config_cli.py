"""`skyeye extract` options: --config YAML plus flag overrides, defaults from ExtractConfig only."""

import argparse

import pytest

from skyeye_core.data import ExtractConfig
from skyeye_core.errors import InputError
from skyeye_ros.commands import extract as cmd


def _args(*argv):
    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    return p.parse_args(["--out", "x", "bag", *argv])


def test_no_flags_give_the_dataclass_defaults():
    assert cmd.config_from_args(_args()) == ExtractConfig()


def test_flags_override_the_config_file_field_by_field(tmp_path):
    y = tmp_path / "ex.yaml"
    y.write_text("every: 3\nintrinsics_from: K\nwindows:\n  implicit_offsets: [0, 1, 2]\n")
    cfg = cmd.config_from_args(_args("--config", str(y), "--pseudolabel-window", "2,10", "--grid", "lite"))
    assert (cfg.every, cfg.intrinsics_from, cfg.grid) == (3, "K", "lite")
    assert cfg.windows.implicit_offsets == (0, 1, 2)
    assert (cfg.windows.pseudolabel_before, cfg.windows.pseudolabel_after) == (2, 10)
    assert cmd.config_from_args(_args("--config", str(y), "--intrinsics", "P")).intrinsics_from == "P"


def test_bad_config_names_the_key(tmp_path):
    y = tmp_path / "ex.yaml"
    y.write_text("windows:\n  pseudolabel_window: [2, 10]\n")
    with pytest.raises(InputError, match=r"ex\.yaml\.windows: unknown key\(s\) \['pseudolabel_window'\]"):
        cmd.config_from_args(_args("--config", str(y)))
    with pytest.raises(InputError, match="--pseudolabel-window: expected two integers"):
        cmd.config_from_args(_args("--pseudolabel-window", "1,2,3"))
    with pytest.raises(InputError, match="every must be >= 1"):
        cmd.config_from_args(_args("--every", "0"))
