"""Checkpoints that carry their profile: ``save_checkpoint`` / ``load_checkpoint``.

File layout (``torch.save`` of a dict, loadable with ``weights_only=True``)::

    {"format": "skyeye-checkpoint", "version": 1,
     "profile": <profile_to_dict(cfg)>, "state_dict": <SkyEyeNet.state_dict()>, "extra": {...}}

``extra`` is free for the trainer (epoch, optimiser state, metrics) but must hold only
tensors, numbers, strings, lists and dicts. Writes go to a temporary sibling and are renamed.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from ..config import ConfigError
from ..errors import InputError
from .config import ModelConfig, profile_from_dict, profile_to_dict
from .skyeye import SkyEyeNet

__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "save_checkpoint", "read_checkpoint", "load_checkpoint"]

CHECKPOINT_FORMAT = "skyeye-checkpoint"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: str | os.PathLike, net: SkyEyeNet, extra: dict[str, Any] | None = None) -> Path:
    """Write ``net`` (weights + its profile) and ``extra`` to ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "profile": profile_to_dict(net.cfg),
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
        "extra": dict(extra or {}),
    }
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        torch.save(payload, tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[ModelConfig, dict, dict]:
    """``(profile, state_dict, extra)`` of a checkpoint; InputError naming the file if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"checkpoint {path}: file not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for bad files
        raise InputError(f"checkpoint {path}: not a torch checkpoint ({str(exc).splitlines()[0]})") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise InputError(f"checkpoint {path}: not a SkyEye checkpoint (no format '{CHECKPOINT_FORMAT}')")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"checkpoint {path}: version {payload.get('version')!r} unsupported; expected {CHECKPOINT_VERSION}")
    try:
        cfg = profile_from_dict(payload["profile"], f"checkpoint {path}: profile")
    except (KeyError, ConfigError) as exc:
        raise InputError(f"checkpoint {path}: bad profile ({exc})") from None
    return cfg, payload.get("state_dict", {}), payload.get("extra", {})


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
