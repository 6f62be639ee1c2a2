"""Training configuration: one frozen :class:`TrainConfig`, loaded from YAML (unknown keys are an error).

Packaged defaults per model profile live in ``skyeye_core/profiles/train_<profile>.yaml``
(``train_lite.yaml``, ``train_paper.yaml``); ``--config FILE`` replaces them and ``overrides``
(library) or CLI flags replace single fields. Every default of the CLI comes from here.
docs/training.md documents each field and why the ``lite`` values differ from the paper's.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Literal

from ..config import ConfigError, config_from_dict, config_to_dict, read_profile_yaml

__all__ = ["TrainConfig", "load_train_config", "train_config_to_dict", "train_profile_of", "PAPER_EPOCHS_BY_PERCENT",
           "TRAIN_PROFILES"]

TRAIN_PROFILES: tuple[str, ...] = ("lite", "paper")

# skyeye-reference.md section 4: the paper's stage-2 epochs per label fraction (Table 2 protocol).
PAPER_EPOCHS_BY_PERCENT: dict[float, int] = {0.1: 300, 1.0: 100, 10.0: 50, 50.0: 30, 100.0: 20}


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation, data and speed settings of ``skyeye train`` (both stages).

    Attributes:
        steps: optimiser steps of the run; 0 = ``epochs`` passes over the (subset of) samples.
        epochs: passes over the samples at 100 % of the labels when ``steps`` is 0.
        scale_epochs_with_percent: with ``--percent p`` the number of epochs follows the paper's
            Table 2 protocol (x 300/20 at 0.1 %, x 100/20 at 1 %, ...; log-interpolated).
        batch_size: samples per step and process.
        optimizer: ``sgd`` (the paper: momentum, Nesterov and weight decay below) or ``adamw``
            (betas 0.9/0.999, decoupled weight decay ``weight_decay``; the lite default: a from-scratch
            network on a short CPU budget learns nothing beyond the class prior with SGD at 0.005 in
            300 steps, see docs/training.md).
        lr: base learning rate (paper: 0.005 stage 1, 0.001 stage 2).
        lr_explicit: base LR of stage 2 (None: ``lr``).
        momentum: SGD momentum (paper 0.9; the official code silently used 0).
        nesterov: Nesterov momentum.
        weight_decay: on every parameter (norm layers included, as the reference).
        milestones: fractions of the run where the LR steps.
        gammas: LR factors relative to the base LR from each milestone on (x0.5, then x0.2).
        ohem: fraction of the hardest labelled pixels/cells kept by the loss (0.25; 1 = plain mean).
        ohem_count_ignored: count ignored pixels in the top-k like the official code (False: the
            k hardest among labelled pixels only; the reference's bug 13).
        implicit_weights: step weights of offsets 0..10 (linspace 1 -> 0.2); must match the
            extract's implicit offsets in length.
        implicit_offsets_per_step: how many of the window's offsets are rendered per step
            (0 = all). Offset 0 is always rendered; the others are a seeded random subset whose
            weights are scaled so the expected loss equals the full one.
        fv_loss_stride: FV logits and labels are compared at 1/stride of the image size
            (labels nearest-sampled at pixel centres).
        fv_render: ``direct`` samples V0 once at frame i's frustum points mapped into frame 0's
            grid (same geometry as warp_voxels, one interpolation); ``warp`` resamples the grid
            with :func:`skyeye_core.model.warp.warp_voxels` first (the reference's two steps).
        flip: horizontal flip with probability 0.5 (image, labels, cx, poses, BEV together).
        brightness, contrast, saturation: colour-jitter amplitudes (factor U(1 - a, 1 + a)).
        train_image_wh: train at this image size (K scaled); None = the profile's ``image_wh``.
        precision: ``fp32``; ``bf16`` (autocast of the whole forward); ``bf16_3d`` (only the 3-D
            refinement in bf16: fastest on AMX CPUs, where bf16 depthwise 2-D convs are slow);
            ``auto`` = bf16 on CUDA, bf16_3d on CPUs with AMX/AVX512-BF16, else fp32.
        channels_last: channels-last memory format for 2-D and 3-D convs.
        num_threads: torch intra-op threads per process; 0 = every core when the machine is idle at
            start (load average < 0.5), else 1 (a busy shared box makes multi-thread steps crawl).
        num_workers: data-loader worker processes (0 = load in the training process).
        device: ``auto`` (CUDA when available), ``cpu`` or ``cuda``.
        seed: seeds init, sampler, augmentation and the ``--percent`` subset.
        log_every: steps between metrics.jsonl lines.
        checkpoint_every: steps between ``step_NNNNNN.pt`` checkpoints (``last.pt`` too).
        keep_checkpoints: how many ``step_*.pt`` to keep (0 = all).
        time_limit_min: stop cleanly after this many minutes (checkpoint written; ``--resume`` goes on).
        stop_at_step: stop cleanly after this global step of the schedule (0 = run to the end), e.g.
            to split a run into sessions; ``--resume`` goes on.
        val_every: optimiser steps between validations on the ``--val`` extracts (0 = never; also none
            without ``--val``). Each appends a ``"split": "val"`` row to ``metrics.jsonl``, keeps
            ``best.pt`` and redraws ``curve.png`` (:mod:`skyeye_core.train.validate`).
        val_frames: at most this many frames of the val extracts (all of them together), spread evenly.
        val_labels: what the explicit stage's val mIoU (the one that selects ``best.pt`` and drives
            early stopping) is scored on: ``pseudo`` (``pseudolabels/`` of the val extracts), ``gt``
            (``bev_gt/``) or ``auto`` (the labels the run trains on). A ``--labels pseudo`` run may not
            select on ``gt`` (its model must not see BEV ground truth anywhere in its making); the GT
            mIoU is still logged as ``miou_gt`` when ``bev_gt/`` exists. The implicit stage is always
            scored on ``fv_semantic/`` of frame t0 (FV head, 10 classes).
        early_stop_patience: stop the run cleanly after this many validations in a row without an
            improvement of more than ``early_stop_min_delta`` over the best val mIoU (0 = off).
        early_stop_min_delta: mIoU points (percent) an improvement must exceed to reset the patience.
    """

    steps: int = 0
    epochs: float = 20.0
    scale_epochs_with_percent: bool = True
    batch_size: int = 3
    optimizer: Literal["sgd", "adamw"] = "sgd"
    lr: float = 0.005
    lr_explicit: float | None = 0.001
    momentum: float = 0.9
    nesterov: bool = False
    weight_decay: float = 1e-4
    milestones: tuple[float, ...] = (0.75, 0.9)
    gammas: tuple[float, ...] = (0.5, 0.2)
    ohem: float = 0.25
    ohem_count_ignored: bool = False
    implicit_weights: tuple[float, ...] = (1.0, 0.84, 0.68, 0.52, 0.36, 0.2)
    implicit_offsets_per_step: int = 0
    fv_loss_stride: int = 1
    fv_render: Literal["direct", "warp"] = "direct"
    flip: bool = True
    brightness: float = 0.2
    contrast: float = 0.2
    saturation: float = 0.2
    train_image_wh: tuple[int, int] | None = None
    precision: Literal["auto", "fp32", "bf16", "bf16_3d"] = "auto"
    channels_last: bool = True
    num_threads: int = 0
    num_workers: int = 0
    device: Literal["auto", "cpu", "cuda"] = "auto"
    seed: int = 0
    log_every: int = 10
    checkpoint_every: int = 500
    keep_checkpoints: int = 3
    time_limit_min: float | None = None
    stop_at_step: int = 0
    val_every: int = 0
    val_frames: int = 40
    val_labels: Literal["auto", "pseudo", "gt"] = "auto"
    early_stop_patience: int = 0
    early_stop_min_delta: float = 0.0

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in fields(self):  # Literal modes (also checked by the loader)
            if typing.get_origin(hints[f.name]) is Literal and getattr(self, f.name) not in typing.get_args(hints[f.name]):
                raise ValueError(f"{f.name}: expected one of {list(typing.get_args(hints[f.name]))}, "
                                 f"got {getattr(self, f.name)!r}")
        if self.steps < 0 or self.epochs <= 0 or self.batch_size <= 0:
            raise ValueError("steps must be >= 0, epochs > 0 and batch_size > 0")
        if len(self.milestones) != len(self.gammas) or list(self.milestones) != sorted(self.milestones):
            raise ValueError(f"milestones {self.milestones} and gammas {self.gammas}: same length, increasing")
        if not 0.0 < self.ohem <= 1.0:
            raise ValueError(f"ohem must be in (0, 1], got {self.ohem}")
        if not self.implicit_weights or self.implicit_offsets_per_step < 0:
            raise ValueError("implicit_weights must be non-empty and implicit_offsets_per_step >= 0")
        if self.fv_loss_stride < 1 or self.checkpoint_every < 1 or self.log_every < 1:
            raise ValueError("fv_loss_stride, checkpoint_every and log_every must be >= 1")
        if self.val_every < 0 or self.val_frames < 1 or self.early_stop_patience < 0 or self.early_stop_min_delta < 0:
            raise ValueError("val_every, early_stop_patience and early_stop_min_delta must be >= 0 and val_frames >= 1")
        if self.train_image_wh is not None and (self.train_image_wh[0] % 32 or self.train_image_wh[1] % 32):
            raise ValueError(f"train_image_wh {self.train_image_wh}: width and height must be multiples of 32")

    def base_lr(self, stage: str) -> float:
        """Base LR of ``stage`` (``implicit`` or ``explicit``)."""
        return self.lr_explicit if stage == "explicit" and self.lr_explicit is not None else self.lr


def train_config_to_dict(cfg: TrainConfig) -> dict:
    """Plain dict (tuples as lists) for ``config.yaml`` and checkpoints."""
    return config_to_dict(cfg)


def train_profile_of(profile: str | Path, model_name: str) -> str:
    """Which train defaults a model profile gets: a packaged profile its own, a model YAML file those of the packaged
    profile it names (``name: lite`` in a copy of lite.yaml with one field changed keeps the lite recipe: AdamW,
    batch 4, no OHEM), any other file the dataclass defaults (the paper's recipe)."""
    return model_name if model_name in TRAIN_PROFILES else str(profile)  # a packaged profile's name is its own


def load_train_config(profile: str, config: str | Path | None = None, overrides: dict | None = None) -> TrainConfig:
    """The packaged ``train_<profile>.yaml`` (or ``config``), then ``overrides`` (field -> value).

    ``profile`` is a packaged profile name (``train_profile_of`` maps a model YAML file to one); any other value
    (a custom model YAML naming no packaged profile) starts from the dataclass defaults.
    """
    if config is not None:
        where, data = read_profile_yaml(config, (), kind="train config")
    elif profile in TRAIN_PROFILES:
        where, data = read_profile_yaml(profile, TRAIN_PROFILES, prefix="train_", kind="train config")
    else:
        where, data = "TrainConfig defaults", {}
    merged = dict(data)
    for k, v in (overrides or {}).items():
        if v is not None:
            merged[k] = v
    try:
        return config_from_dict(TrainConfig, merged, where)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
