"""The explicit sub-command table of skyeye_ros.cli agrees with skyeye_ros/commands/."""

from pathlib import Path

import skyeye_ros.commands
from skyeye_ros import cli


def test_every_command_module_is_in_the_table_once():
    pkg = Path(skyeye_ros.commands.__file__).parent
    on_disk = {p.stem for p in pkg.glob("*.py") if not p.stem.startswith("_")}
    assert len(set(cli.COMMANDS)) == len(cli.COMMANDS), "a command is listed twice"
    assert on_disk - set(cli.COMMANDS) == set(), "command modules missing from cli.COMMANDS"


def test_parser_has_a_sub_parser_per_existing_module():
    mods = cli.command_modules()
    for m in mods:
        assert callable(m.run) and callable(m.add_arguments) and isinstance(m.NAME, str) and m.HELP
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert sorted(sub.choices) == sorted(m.NAME for m in mods)
    assert "info" in sub.choices and "extract" in sub.choices


def test_a_listed_module_not_in_the_tree_is_left_out(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ("info", "no_such_command_yet"))
    assert [m.NAME for m in cli.command_modules()] == ["info"]
