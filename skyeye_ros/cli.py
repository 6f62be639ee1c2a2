"""The ``skyeye`` command: a thin argparse shell over library functions.

Each sub-command lives in its own module under :mod:`skyeye_ros.commands` and defines::

    NAME = "info"                       # sub-command name
    HELP = "one line for --help"
    def add_arguments(parser): ...      # argparse arguments
    def run(args) -> int: ...           # calls the library function; returns the exit code

The modules are listed in :data:`COMMANDS` (one line each, in ``--help`` order), so reading
this file shows every sub-command and the module behind it. A new command module adds its line
there. A listed module that is not in the tree (yet) is left out of the parser rather than
breaking every other command; ``tests/ros/io/test_cli_table.py`` checks the table and the
directory agree.

Modules import heavy dependencies (torch, onnxruntime) inside ``run`` so that ``skyeye
--help`` stays fast. Errors of type SkyEyeError/ValueError/OSError print as one line
``skyeye <cmd>: error: ...`` and exit 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from types import ModuleType

from skyeye_core.errors import SkyEyeError

__all__ = ["COMMANDS", "main", "build_parser", "command_modules"]

# Sub-command modules of skyeye_ros.commands, one line each (add yours here).
COMMANDS: tuple[str, ...] = (
    "info",
    "simulate",
    "kitti360_to_bag",
    "extract",
    "train_depth",
    "predict_depth",
    "eval_depth",
    "check_extrinsics",
    "pseudolabel",
    "model_report",
    "train",
    "export",
    "evaluate",
    "replay",
    "demo",
)


def command_modules() -> list[ModuleType]:
    """The modules of :data:`COMMANDS` that exist, in table order."""
    mods = []
    for name in COMMANDS:
        full = f"skyeye_ros.commands.{name}"
        try:
            mods.append(importlib.import_module(full))
        except ModuleNotFoundError as exc:
            if exc.name != full:  # a missing dependency inside an existing module is a real error
                raise
    return mods


def build_parser() -> argparse.ArgumentParser:
    """Parser with one sub-parser per command module."""
    parser = argparse.ArgumentParser(prog="skyeye", description="SkyEye BEV semantic mapping: offline tools.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in command_modules():
        p = sub.add_parser(mod.NAME, help=getattr(mod, "HELP", ""), description=getattr(mod, "HELP", ""))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _name=mod.NAME)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``skyeye`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print(f"skyeye {args._name}: interrupted", file=sys.stderr)
        return 130
    except (SkyEyeError, ValueError, OSError) as exc:
        text = str(exc)
        if text.startswith("Caught ") and "Original Traceback" in text:  # torch DataLoader worker: the original's line
            text = text.rstrip().splitlines()[-1].split(": ", 1)[-1]
        msg = text.splitlines()[0] if text else type(exc).__name__
        print(f"skyeye {args._name}: error: {msg}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
