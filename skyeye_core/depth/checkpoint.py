"""Depth checkpoints: one ``torch.save`` dict, written atomically (temporary file + rename).

Keys: ``kind`` ("skyeye_depth"), ``version``, ``config`` (the profile as a dict), ``model``,
``optimizer``, ``step``, ``total_steps``, ``complete``, ``curve`` (loss-curve points),
``rng`` (sampler state), ``elapsed_s``, ``extracts``.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from ..errors import InputError
from .config import DepthConfig, depth_config_from_dict
from .network import DepthNet, build_depth_net

__all__ = ["CHECKPOINT_KIND", "save_checkpoint", "load_checkpoint", "load_depth_model"]

CHECKPOINT_KIND = "skyeye_depth"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: str | Path, state: dict) -> None:
    """Write ``state`` to ``path`` via a temporary sibling and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        torch.save({"kind": CHECKPOINT_KIND, "version": CHECKPOINT_VERSION, **state}, tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict; InputError naming the file when it is not a depth checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: checkpoint not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:
        raise InputError(f"{path}: not a readable torch checkpoint ({str(exc).splitlines()[0]})") from None
    if not isinstance(state, dict) or state.get("kind") != CHECKPOINT_KIND:
        raise InputError(f"{path}: not a SkyEye depth checkpoint (kind {state.get('kind') if isinstance(state, dict) else None!r})")
    if state.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"{path}: depth checkpoint version {state.get('version')}, expected {CHECKPOINT_VERSION}")
    return state


def load_depth_model(path: str | Path) -> tuple[DepthNet, DepthConfig, dict]:
    """``(net in eval mode, config, checkpoint dict)`` of a depth checkpoint."""
    state = load_checkpoint(path)
    cfg = depth_config_from_dict(state["config"], f"{path}:config")
    net = build_depth_net(cfg)
    net.load_state_dict(state["model"])
    net.eval()
    return net, cfg, state
