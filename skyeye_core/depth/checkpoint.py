"""Depth checkpoints in the project's one checkpoint format (:mod:`skyeye_core.model.checkpoint`).

Keys: ``kind`` ("skyeye_depth"), ``version``, ``config`` (the profile as a dict), ``model``,
``optimizer``, ``step``, ``total_steps``, ``complete``, ``curve`` (loss-curve points),
``rng`` (sampler state), ``elapsed_s``, ``extracts``. Written and read by the shared
:func:`~skyeye_core.model.checkpoint.save_state` / :func:`~skyeye_core.model.checkpoint.load_state`
(temp-then-rename); the depth version stays 1, so every depth checkpoint written so far loads.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..model.checkpoint import load_state, save_state
from .config import DepthConfig, depth_config_from_dict
from .network import DepthNet, build_depth_net

__all__ = ["CHECKPOINT_KIND", "save_checkpoint", "load_checkpoint", "load_depth_model"]

CHECKPOINT_KIND = "skyeye_depth"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: str | Path, state: dict) -> None:
    """Write ``state`` to ``path`` via a temporary sibling and a rename."""
    state = {k: v for k, v in state.items() if k not in ("kind", "version")}
    save_state(path, CHECKPOINT_KIND, state, version=CHECKPOINT_VERSION)


def load_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict; InputError naming the file when it is not a depth checkpoint."""
    return load_state(path, (CHECKPOINT_KIND,), versions=(CHECKPOINT_VERSION,), weights_only=False)


def load_depth_model(path: str | Path) -> tuple[DepthNet, DepthConfig, dict]:
    """``(net in eval mode, config, checkpoint dict)`` of a depth checkpoint.

    The network is built from the checkpoint's own profile (an older profile keeps working after the packaged
    one changes) without its ``encoder.backbone_weights``: the checkpoint's weights replace them anyway, so
    predicting needs no pretrained-weights package.
    """
    state = load_checkpoint(path)
    cfg = depth_config_from_dict(state["config"], f"{path}:config")
    net = build_depth_net(replace(cfg, encoder=replace(cfg.encoder, backbone_weights=None)))
    net.load_state_dict(state["model"])
    net.eval()
    return net, cfg, state
