"""The ``skyeye`` command: a thin argparse shell over library functions.

Each sub-command lives in its own module under :mod:`skyeye_ros.commands` and defines::

    NAME = "info"                       # sub-command name
    HELP = "one line for --help"
    def add_arguments(parser): ...      # argparse arguments
    def run(args) -> int: ...           # calls the library function; returns the exit code

Modules import heavy dependencies (torch, onnxruntime) inside ``run`` so that ``skyeye
--help`` stays fast. Errors of type SkyEyeError/ValueError/OSError print as one line
``skyeye <cmd>: error: ...`` and exit 1.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from skyeye_core.errors import SkyEyeError

from . import commands as _commands_pkg

__all__ = ["main", "build_parser"]


def _command_modules() -> list:
    mods = []
    for info in sorted(pkgutil.iter_modules(_commands_pkg.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{_commands_pkg.__name__}.{info.name}")
        if hasattr(mod, "NAME") and hasattr(mod, "run"):
            mods.append(mod)
    return mods


def build_parser() -> argparse.ArgumentParser:
    """Parser with one sub-parser per command module."""
    parser = argparse.ArgumentParser(prog="skyeye", description="SkyEye BEV semantic mapping: offline tools.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in _command_modules():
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
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"skyeye {args._name}: error: {msg}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
