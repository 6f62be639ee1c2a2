"""The project's one checkpoint format (DESIGN.md section 7) and its one writer/reader.

Every checkpoint is a ``torch.save`` dict written temp-then-rename::

    {"kind": "skyeye_bev" | "skyeye_depth", "version": 2, "profile": <profile dict>,
     "config": <resolved train config>, "model": <state_dict>, "optimizer": ..., "scheduler": ...,
     "rng": ..., "step": int, "epoch": int, ...}

:func:`save_state` / :func:`load_state` write and read any kind (the depth checkpoints of
:mod:`skyeye_core.depth.checkpoint` use them too); :func:`save_checkpoint` /
:func:`load_checkpoint` are the BEV-network shorthands (the profile rebuilds the network).
Files of the first BEV format (``{"format": "skyeye-checkpoint", "version": 1, "state_dict",
"extra"}``) still load. BEV checkpoints hold only tensors, numbers, strings, lists and dicts and
load with ``weights_only=True``.

A process killed at any moment (SIGKILL, power) leaves every checkpoint either complete or absent, plus at most a
temporary ``.NAME.PID.tmp``; :func:`recover_last` turns a run directory into one ``--resume`` can continue.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from ..atomic import atomic_path
from ..config import ConfigError
from ..errors import InputError
from .config import ModelConfig, profile_from_dict, profile_to_dict
from .skyeye import SkyEyeNet
from .torch_file import read_torch_file

__all__ = ["BEV_KIND", "CHECKPOINT_VERSION", "LEGACY_FORMAT", "save_state", "load_state", "save_checkpoint",
           "read_checkpoint", "load_checkpoint", "recover_last"]

BEV_KIND = "skyeye_bev"
CHECKPOINT_VERSION = 2
LEGACY_FORMAT = "skyeye-checkpoint"  # version-1 BEV files
_RESERVED = ("kind", "version", "profile", "model")
_STEP_FILE = re.compile(r"step_(\d+)\.pt$")
_TMP_FILE = re.compile(r"^\..+\.(\d+)\.tmp$")


def save_state(path: str | os.PathLike, kind: str, payload: dict[str, Any], version: int = CHECKPOINT_VERSION) -> Path:
    """Write ``{"kind": kind, "version": version, **payload}`` to ``path`` (temp file, then rename)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save({"kind": kind, "version": version, **payload}, tmp)
    return path


def load_state(path: str | os.PathLike, kinds: tuple[str, ...], versions: tuple[int, ...] = (CHECKPOINT_VERSION,),
               weights_only: bool = True) -> dict:
    """The checkpoint dict at ``path``; InputError naming the file when it is missing, unreadable,
    of another kind or of an unsupported version. A version-1 BEV file is converted to the
    current layout."""
    path = Path(path)
    state = read_torch_file(path, "checkpoint", "a readable torch checkpoint", weights_only=weights_only)
    if isinstance(state, dict) and state.get("format") == LEGACY_FORMAT and BEV_KIND in kinds:
        if state.get("version") != 1:
            raise InputError(f"checkpoint {path}: version {state.get('version')!r} unsupported")
        state = {"kind": BEV_KIND, "version": CHECKPOINT_VERSION, "profile": state.get("profile"),
                 "model": state.get("state_dict", {}), **dict(state.get("extra") or {})}
    kind = state.get("kind") if isinstance(state, dict) else None
    if kind not in kinds:
        what = " or ".join(kinds)
        raise InputError(f"checkpoint {path}: not a SkyEye checkpoint of kind {what} (kind {kind!r})")
    if state.get("version") not in versions:
        raise InputError(f"checkpoint {path}: version {state.get('version')!r} unsupported; expected {list(versions)}")
    return state


def save_checkpoint(path: str | os.PathLike, net: SkyEyeNet, extra: dict[str, Any] | None = None) -> Path:
    """Write ``net`` (weights + its profile) and ``extra`` (config, optimizer, scheduler, rng,
    step, epoch, ...) to ``path`` atomically; returns the path."""
    extra = dict(extra or {})
    bad = [k for k in _RESERVED if k in extra]
    if bad:
        raise ValueError(f"save_checkpoint: extra may not set {bad}")
    model = net.module if hasattr(net, "module") else net
    payload = {"profile": profile_to_dict(model.cfg),
               "model": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra}
    return save_state(path, BEV_KIND, payload)


def read_checkpoint(path: str | os.PathLike) -> tuple[ModelConfig, dict, dict]:
    """``(profile, state_dict, extra)`` of a BEV checkpoint (extra: every other key)."""
    state = load_state(path, (BEV_KIND,))
    try:
        cfg = profile_from_dict(state["profile"], f"checkpoint {path}: profile")
    except (KeyError, ConfigError) as exc:
        raise InputError(f"checkpoint {path}: bad profile ({exc})") from None
    extra = {k: v for k, v in state.items() if k not in _RESERVED}
    return cfg, state.get("model", {}), extra


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> tuple[SkyEyeNet, dict]:
    """Rebuild the network of a checkpoint with its weights; returns ``(net, extra)``.

    The profile's ``backbone_weights`` path is dropped (``net.cfg`` has None): the checkpoint
    already holds those weights, and the file need not exist where the checkpoint is used.
    """
    cfg, state, extra = read_checkpoint(path)
    net = SkyEyeNet(replace(cfg, encoder=replace(cfg.encoder, backbone_weights=None)))
    result = net.load_state_dict(state, strict=False)
    if result.missing_keys or result.unexpected_keys:
        bad = (result.missing_keys or result.unexpected_keys)[0]
        raise InputError(f"checkpoint {path}: weights do not match its profile "
                         f"({len(result.missing_keys)} missing, {len(result.unexpected_keys)} unexpected; first: {bad})")
    return net.to(map_location), extra


def _alive(pid: int) -> bool:
    """A process ``pid`` exists (its temporary file may still be being written)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def recover_last(run: str | os.PathLike) -> Path | None:
    """``RUN/last.pt`` ready for ``--resume``; None when the run holds no checkpoint.

    A training process killed at any moment leaves complete checkpoints only (temp-then-rename), so:

    * temporary files of writers that are no longer running (``.last.pt.PID.tmp``) are removed;
    * ``last.pt`` missing while ``step_NNNNNN.pt`` files exist (the kill came during the first write of ``last.pt``,
      just after ``step_NNNNNN.pt``) is restored from the newest step file (a copy, then a rename);
    * otherwise ``last.pt`` is used as it is (a kill between a step file and ``last.pt`` resumes from the previous
      checkpoint, which reaches the same weights).
    """
    run = Path(run)
    if not run.is_dir():
        return None
    for p in run.iterdir():
        m = _TMP_FILE.match(p.name)
        if m and p.is_file() and not _alive(int(m.group(1))):
            p.unlink(missing_ok=True)
    last = run / "last.pt"
    if last.is_file():
        return last
    steps = sorted((int(m.group(1)), p) for p in run.glob("step_*.pt") if (m := _STEP_FILE.match(p.name)))
    if not steps:
        return None
    with atomic_path(last) as tmp:
        shutil.copyfile(steps[-1][1], tmp)
    return last
