"""Depth-network profiles: frozen dataclasses loaded from ``skyeye_core/profiles/depth_<name>.yaml``.

``load_depth_profile("lite")`` reads the packaged ``depth_lite.yaml``; a path reads any file.
Unknown keys are an error (naming the file and key).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

from ..classes import FV_CLASSES
from ..config import config_from_dict, config_to_dict, read_profile_yaml
from ..model.config import EncoderConfig
from .geometric import VERTICAL_FV, GeometricDepthConfig

__all__ = [
    "DecoderConfig",
    "LossConfig",
    "AugmentConfig",
    "TrainConfig",
    "DepthConfig",
    "DEPTH_PROFILE_NAMES",
    "load_depth_profile",
    "depth_config_from_dict",
    "depth_config_to_dict",
]

DEPTH_PROFILE_NAMES: tuple[str, ...] = ("lite", "paper")
GroundClasses = Literal["flat", "geometric"]
MaskRule = Literal["class", "warp"]


@dataclass(frozen=True)
class DecoderConfig:
    """Monodepth2-style decoder on the stride-8 fused features (skyeye-reference.md 7.1).

    Attributes:
        channels: output channels of the three upsampling stages (stride 4, 2, 1).
        skips: concatenate the backbone taps at strides 4 and 2 after upsampling (Monodepth2
            skip links; the reference proposes none).
        scales: disparity outputs, 0 = full resolution, 1 = 1/2, 2 = 1/4.
    """

    channels: tuple[int, int, int] = (64, 32, 16)
    skips: bool = True
    scales: tuple[int, ...] = (0, 1, 2)

    def __post_init__(self) -> None:
        if len(self.channels) != 3 or min(self.channels) <= 0:
            raise ValueError(f"decoder.channels must be three positive ints, got {self.channels}")
        if not self.scales or any(s not in (0, 1, 2) for s in self.scales) or 0 not in self.scales:
            raise ValueError(f"decoder.scales must be a subset of (0, 1, 2) containing 0, got {self.scales}")


@dataclass(frozen=True)
class LossConfig:
    """Monodepth2 photometric objective with known poses.

    Attributes:
        source_offsets: neighbouring frames (extract index offsets, same scene) warped into
            the target with the odometry poses ``T_cami_cam0``.
        ssim_weight: alpha of ``alpha * (1 - SSIM) / 2 + (1 - alpha) * L1``.
        smoothness_weight: edge-aware smoothness weight (divided by 2^scale).
        automask: Monodepth2 auto-masking (identity reprojection joins the per-pixel minimum).
        min_reprojection: per-pixel minimum over sources (else the mean).
        full_res_scales: score every scale at full resolution (Monodepth2); False scores each
            scale at its own resolution (Monodepth1, about half the loss cost).
        semantic_mask: use the target's FV labels to find the pixels of movable classes (person / two-wheeler /
            car / truck, dilated by ``mask_dilate_px``): they may move, which breaks the static-scene warp.
        mask_rule: what the semantic mask leaves out of the photometric term. ``class``: every movable-class pixel
            (parked vehicles too, so near vehicles get no photometric supervision); ``warp``: only the movable-class
            pixels that violate the static warp (:func:`skyeye_core.depth.losses.motion_mask`: best warped error
            above ``motion_ratio`` x the image's median and above ``motion_floor``).
        motion_ratio, motion_floor: the ``warp`` rule's threshold, relative to the image and absolute.
        motion_sweep: with ``warp``, also try this many constant depths, evenly spaced in inverse depth over
            ``motion_sweep_m`` (near, far), besides the predicted one: a pixel is moving only when no depth explains
            it (a parked vehicle whose predicted depth is still wrong is not masked); 0 = the predicted depth only.
        mask_dilate_px: dilation of the movable-class region (the SSIM window reaches one pixel beyond an object).
        ground_weight: weight of the ground-plane term: ``|log d - log d_geo|`` on the pixels with geometric depth
            (:mod:`skyeye_core.depth.geometric`, from the FV label and the camera height/pitch of ``T_base_cam``);
            0 = off.
        ground_classes: ``flat`` (road, sidewalk, terrain: the plane itself) or ``geometric`` (also the vertical
            classes standing on it, stixels).
        edge_hinge_weight: weight of the bottom-edge hinge: a run of ``edge_hinge_classes`` pixels touching the
            image's bottom row (cut by the image edge, no visible ground contact) must be nearer than the road
            plane at the bottom edge of that column (:func:`skyeye_core.depth.geometric.bottom_edge_bound`);
            ``relu(log d - log(bound (1 + edge_hinge_margin)))`` averaged over those pixels; 0 = off.
        edge_hinge_margin: relative slack of that bound (roofs and windscreens lean back from the contact plane).
        edge_hinge_classes: FV class names whose bottom-edge runs get the hinge.
        ground_propagate_offsets: earlier frames (negative extract index offsets, same scene) whose geometric depth
            of building / vegetation / car / truck is carried into the target by odometry where the target has
            none of its own (:mod:`skyeye_core.depth.propagate`: near objects whose ground contact left the image);
            applies only with ``ground_classes: geometric`` and ``ground_weight > 0`` (the term it feeds); empty = off.
        ground_propagate_min_sources: earlier frames that must land on a pixel and agree for it to keep a depth.
        ground_propagate_agree_rel: their relative agreement with the median (moving objects disagree).
        ground_canopy_height_m: with ``ground_classes: geometric``, vegetation stixel pixels higher than this above
            their ground contact get no geometric depth (tree crowns overhang their trunk; the stixel's vertical
            plane puts them too far: :class:`skyeye_core.depth.geometric.GeometricDepthConfig`), in the target and
            in the frames carried into it; with ``edge_hinge_weight > 0`` that depth becomes their upper bound in
            the hinge instead (a crown is nearer than the plane through its trunk); null = the whole run keeps it.
        ground_roof_height_m: the same for car pixels higher than this above their contact (bonnet, roof, glasshouse:
            farther than the face the stixel places); with ``edge_hinge_weight > 0`` they are held in a band instead:
            at least that depth and at most ``1 + roof_band_rel`` times it (a car is a few metres long), in the same
            mean as the bottom-edge and crown bounds; applies only with ``ground_classes: geometric`` and
            ``ground_weight > 0``; null = off.
        roof_band_rel: the band's relative width (0.3: a roof 3 m behind the face at 10 m).
        ground_overhang_m: with ``ground_classes: geometric``, per object class the lateral reach of the stixels'
            overhang rule (``GeometricDepthConfig.overhang_m``, e.g. ``{person: 0.3, two_wheeler: 0.6, truck:
            0.3}``: a bicycle's frame seen side-on, a rider's legs, a cargo box wider than its chassis take the
            object's nearer contact beside them), in the target and in the frames carried into it; null = off.
    """

    source_offsets: tuple[int, ...] = (-1, 1)
    ssim_weight: float = 0.85
    smoothness_weight: float = 1e-3
    automask: bool = True
    min_reprojection: bool = True
    full_res_scales: bool = True
    semantic_mask: bool = False
    mask_rule: MaskRule = "class"
    motion_ratio: float = 2.0
    motion_floor: float = 0.02
    motion_sweep: int = 0
    motion_sweep_m: tuple[float, float] = (2.0, 80.0)
    mask_dilate_px: int = 1
    ground_weight: float = 0.0
    ground_classes: GroundClasses = "flat"
    edge_hinge_weight: float = 0.0
    edge_hinge_margin: float = 0.0
    edge_hinge_classes: tuple[str, ...] = ("building", "person", "two_wheeler", "car", "truck")
    ground_propagate_offsets: tuple[int, ...] = ()
    ground_propagate_min_sources: int = 2
    ground_propagate_agree_rel: float = 0.1
    ground_canopy_height_m: float | None = None
    ground_roof_height_m: float | None = None
    roof_band_rel: float = 0.3
    ground_overhang_m: Mapping[str, float] | tuple[tuple[str, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.ground_overhang_m is not None:
            try:
                norm = GeometricDepthConfig(overhang_m=self.ground_overhang_m).overhang_m
            except (TypeError, ValueError) as exc:
                raise ValueError(f"loss.ground_overhang_m: {exc}") from None
            object.__setattr__(self, "ground_overhang_m", norm)
        for key in ("ground_canopy_height_m", "ground_roof_height_m"):
            v = getattr(self, key)
            if v is not None and not v > 0:
                raise ValueError(f"loss.{key} must be > 0 m or null, got {v}")
        if not (math.isfinite(self.roof_band_rel) and self.roof_band_rel > 0):
            raise ValueError(f"loss.roof_band_rel must be > 0, got {self.roof_band_rel}")
        if self.ground_propagate_offsets:
            offs = self.ground_propagate_offsets
            if any(o >= 0 for o in offs) or len(set(offs)) != len(offs):
                raise ValueError(f"loss.ground_propagate_offsets must be distinct negative offsets (earlier frames), "
                                 f"got {offs}")
            if not (1 <= self.ground_propagate_min_sources <= len(self.ground_propagate_offsets)
                    and self.ground_propagate_agree_rel > 0):
                raise ValueError("loss.ground_propagate_min_sources must be in [1, len(offsets)] and "
                                 "loss.ground_propagate_agree_rel > 0")
        if self.ground_classes not in get_args(GroundClasses):
            raise ValueError(f"loss.ground_classes must be one of {get_args(GroundClasses)}, got {self.ground_classes!r}")
        if not (self.ground_weight >= 0 and self.mask_dilate_px >= 0):
            raise ValueError("loss.ground_weight and loss.mask_dilate_px must be >= 0")
        if self.mask_rule not in get_args(MaskRule):
            raise ValueError(f"loss.mask_rule must be one of {get_args(MaskRule)}, got {self.mask_rule!r}")
        if not (self.motion_ratio > 0 and self.motion_floor >= 0 and self.motion_sweep >= 0):
            raise ValueError("loss.motion_ratio must be > 0, loss.motion_floor and loss.motion_sweep >= 0")
        if len(self.motion_sweep_m) != 2 or not 0 < self.motion_sweep_m[0] < self.motion_sweep_m[1]:
            raise ValueError(f"loss.motion_sweep_m must be (near, far) with 0 < near < far, got {self.motion_sweep_m}")
        if not (self.edge_hinge_weight >= 0 and self.edge_hinge_margin >= 0):
            raise ValueError("loss.edge_hinge_weight and loss.edge_hinge_margin must be >= 0")
        vertical = [FV_CLASSES[i] for i in VERTICAL_FV]
        bad = [c for c in self.edge_hinge_classes if c not in vertical]
        if bad:
            raise ValueError(f"loss.edge_hinge_classes: {bad} not vertical FV classes; expected some of {vertical}")
        if not self.source_offsets or 0 in self.source_offsets:
            raise ValueError(f"loss.source_offsets must be non-empty and exclude 0, got {self.source_offsets}")
        if not 0.0 <= self.ssim_weight <= 1.0:
            raise ValueError(f"loss.ssim_weight must be in [0, 1], got {self.ssim_weight}")


@dataclass(frozen=True)
class AugmentConfig:
    """Training augmentation (network input only for colour; whole sample for the flip).

    Attributes:
        flip: horizontal flip with probability 0.5 (images, cx and poses mirrored together).
        colour_jitter: brightness/contrast/saturation jitter amplitude (0 = off), p = 0.5.
    """

    flip: bool = True
    colour_jitter: float = 0.2


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation.

    Attributes:
        steps: optimiser steps (0: ``epochs`` over the training samples).
        epochs: used when ``steps`` is 0.
        batch_size: samples per step.
        lr: Adam learning rate; multiplied by ``lr_decay`` after ``lr_decay_at`` x steps.
        checkpoint_every: steps between checkpoints (atomic; training resumes from the last).
        log_every: steps between loss-curve points.
        num_threads: torch intra-op threads.
        seed: RNG seed (sampling, augmentation, init).
    """

    steps: int = 0
    epochs: int = 20
    batch_size: int = 12
    lr: float = 1e-4
    lr_decay: float = 0.1
    lr_decay_at: float = 0.75
    weight_decay: float = 0.0
    checkpoint_every: int = 500
    log_every: int = 25
    num_threads: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        if self.steps < 0 or self.epochs < 0 or (self.steps == 0 and self.epochs == 0):
            raise ValueError("train: set steps > 0 or epochs > 0")
        if self.batch_size < 1 or self.lr <= 0 or self.checkpoint_every < 1 or self.log_every < 1:
            raise ValueError("train: batch_size, lr, checkpoint_every and log_every must be positive")


@dataclass(frozen=True)
class DepthConfig:
    """A depth-network profile.

    Attributes:
        name: profile name (stored in checkpoints).
        image_wh: network input (W, H), multiples of 32; extract images are resized to it.
        min_depth_m, max_depth_m: the sigmoid disparity is scaled to [1/max, 1/min].
        init_depth_m: depth every pixel starts at (bias of the disparity heads).
    """

    name: str
    image_wh: tuple[int, int]
    min_depth_m: float = 0.1
    max_depth_m: float = 80.0
    init_depth_m: float = 10.0
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    decoder: DecoderConfig = field(default_factory=DecoderConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        w, h = self.image_wh
        if w <= 0 or h <= 0 or w % 32 or h % 32:
            raise ValueError(f"image_wh must be positive multiples of 32, got {self.image_wh}")
        if not 0 < self.min_depth_m < self.init_depth_m < self.max_depth_m:
            raise ValueError(f"need 0 < min_depth_m < init_depth_m < max_depth_m, got {self.min_depth_m}, "
                             f"{self.init_depth_m}, {self.max_depth_m}")


def depth_config_from_dict(data: dict, where: str = "depth profile") -> DepthConfig:
    """Build a :class:`DepthConfig` from a mapping."""
    return config_from_dict(DepthConfig, data, where)


def depth_config_to_dict(cfg: DepthConfig) -> dict:
    """Plain dict that :func:`depth_config_from_dict` reads back."""
    return config_to_dict(cfg)


def load_depth_profile(name_or_path: str | Path) -> DepthConfig:
    """A packaged depth profile by name (``lite``, ``paper``) or a YAML file."""
    where, data = read_profile_yaml(name_or_path, DEPTH_PROFILE_NAMES, prefix="depth_", kind="depth profile")
    return depth_config_from_dict(data, where)
