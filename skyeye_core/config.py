"""Frozen-dataclass configs loaded from YAML; unknown keys are an error.

Usage::

    @dataclass(frozen=True)
    class DepthConfig:
        lr: float = 1e-4
        scales: tuple[int, ...] = (0, 1, 2)

    cfg = load_config(DepthConfig, "msg_configs/depth_lite.yaml")
    cfg = replace_config(cfg, {"lr": 2e-4})

Nested dataclass fields are built from nested mappings; lists become tuples where the
field's type says ``tuple``. Modes are ``Literal[...]`` (or ``Enum``) fields, checked when the
config loads. Errors name the file and the offending key (``pl.yaml.lift: expected one of
['depth', 'ipm'], got 'ipm2'``).

This is the one loader of the project: every stage config (extract, depth, pseudolabels, train)
and every YAML settings file goes through :func:`load_config` / :func:`config_from_dict`;
:func:`replace_config` applies CLI overrides (nested mappings for nested sections) with the
same checks.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

__all__ = ["ConfigError", "load_config", "config_from_dict", "config_to_dict", "replace_config", "read_profile_yaml"]

T = TypeVar("T")


class ConfigError(ValueError):
    """A config file or mapping does not match its dataclass.

    ``unknown_keys`` names the unknown top-level keys when that is the error (else empty), so a
    caller can add a hint for a key that moved elsewhere.
    """

    def __init__(self, message: str, unknown_keys: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.unknown_keys = tuple(unknown_keys)


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin is Literal:
        choices = typing.get_args(tp)
        if value not in choices or isinstance(value, bool) != any(isinstance(c, bool) for c in choices):
            raise ConfigError(f"{where}: expected one of {list(choices)}, got {value!r}")
        return value
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        if isinstance(value, tp):
            return value
        for member in tp:
            if value == member.value or value == member.name:
                return member
        raise ConfigError(f"{where}: expected one of {[m.value for m in tp]}, got {value!r}")
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping for {tp.__name__}, got {type(value).__name__}")
        return config_from_dict(tp, value, where)
    if origin is tuple and isinstance(value, (list, tuple)):
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, where) for v in value)
        if args and len(args) != len(value):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, where) for a, v in zip(args, value)) if args else tuple(value)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(args[0], value, where) if len(args) == 1 else value
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if tp in (int, float) and isinstance(value, bool):
        raise ConfigError(f"{where}: expected {tp.__name__}, got {value!r}")
    if tp in (int, float, str, bool) and not isinstance(value, tp):
        raise ConfigError(f"{where}: expected {tp.__name__}, got {value!r}")
    return value


def config_from_dict(cls: type[T], data: dict | None, where: str = "config") -> T:
    """Build dataclass ``cls`` from a mapping; unknown keys raise :class:`ConfigError`."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; valid keys: {sorted(names)}", tuple(unknown))
    kwargs = {k: _convert(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def load_config(cls: type[T], path: str | Path) -> T:
    """Load a YAML file into dataclass ``cls`` (errors name the file)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    return config_from_dict(cls, data or {}, str(path))


def config_to_dict(cfg: Any) -> dict:
    """Plain nested dict (tuples as lists) of a dataclass config, for JSON/YAML."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, enum.Enum):
            return v.value
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        return v

    return conv(cfg)


def _merge(base: dict, overrides: dict, where: str) -> dict:
    out = dict(base)
    for k, v in overrides.items():
        if k not in base:
            raise ConfigError(f"{where}: unknown key {k!r}; valid keys: {sorted(base)}")
        out[k] = _merge(base[k], v, f"{where}.{k}") if isinstance(base[k], dict) and isinstance(v, dict) else v
    return out


def replace_config(cfg: T, overrides: dict, where: str | None = None) -> T:
    """Copy of ``cfg`` with ``overrides`` applied (validated like a file).

    Nested sections take nested mappings (``{"windows": {"pseudolabel_after": 10}}``) and keep
    the fields not named. ``where`` (default ``"<Class> override"``) starts the error messages.
    """
    where = where or f"{type(cfg).__name__} override"
    return config_from_dict(type(cfg), _merge(config_to_dict(cfg), dict(overrides), where), where)


def read_profile_yaml(name_or_path: str | Path, packaged: tuple[str, ...], prefix: str = "",
                      kind: str = "profile") -> tuple[str, dict]:
    """The mapping of a packaged profile (``skyeye_core/profiles/<prefix><name>.yaml``) or of a YAML file.

    Returns ``(where, data)``: ``where`` names the file for error messages.
    """
    from importlib import resources

    text_name = str(name_or_path)
    if text_name in packaged:
        ref = resources.files("skyeye_core").joinpath("profiles", f"{prefix}{text_name}.yaml")
        where, text = f"profiles/{prefix}{text_name}.yaml", ref.read_text()
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ConfigError(f"{kind} {text_name!r}: neither a packaged {kind} {list(packaged)} nor a file")
        where, text = str(path), path.read_text()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{where}: not valid YAML ({exc})") from None
    return where, data or {}
