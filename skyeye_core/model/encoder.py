"""The image encoder: torchvision backbone + FPN neck + multi-scale fusion (reference 2.1-2.2).

Usable on its own (the self-supervised depth network reuses it)::

    enc = build_encoder(load_profile("lite"))          # or an EncoderConfig
    feat_fused, feat_wide = enc(image)                   # image: (B, 3, H, W) float RGB in [0, 1]
    taps = enc.backbone_taps(image)                      # {2: ..., 4: ..., 8: ..., 16: ..., 32: ...}

Input convention: RGB, float in [0, 1]; the ImageNet normalisation happens inside
(:attr:`Encoder.mean`, :attr:`Encoder.std` buffers), so callers never normalise.
H and W should be multiples of 32; other sizes work (feature maps are ceil(H / 8)).
Weights: the backbone keeps its own init (Kaiming), the neck and fusion get Kaiming-He init;
``backbone_weights`` is ``imagenet`` (the state dict a registry package installs, found through
the package: EfficientNet-Lite0 only), a local state dict path (torchvision layout, or the
EfficientNet-PyTorch layout for ``efficientnet_lite0``) or None/``none``. Nothing is ever downloaded.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from ..errors import InputError
from .config import BACKBONES, INPUT_NORMS, EncoderConfig, ModelConfig
from .efficientnet_lite import build_efficientnet_lite0, imagenet_weights_path, load_efficientnet_lite_weights
from .fusion import FPNNeck, MultiScaleFusion
from .layers import SeparableConv, kaiming_init
from .torch_file import read_torch_file

__all__ = ["IMAGENET_MEAN", "IMAGENET_STD", "Encoder", "build_encoder", "build_backbone", "load_backbone_weights",
           "load_pretrained"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def build_backbone(name: str) -> nn.Sequential:
    """The features of ``name`` (torchvision's, or :mod:`.efficientnet_lite`), truncated after the stride-32 tap, random init."""
    import torchvision.models as tvm

    if name not in BACKBONES:
        raise ValueError(f"unknown backbone {name!r}; expected one of {sorted(BACKBONES)}")
    if name == "efficientnet_lite0":
        return build_efficientnet_lite0()
    model = getattr(tvm, name)(weights=None)
    last = BACKBONES[name][0][-1]
    return nn.Sequential(*list(model.features.children())[: last + 1])


def load_backbone_weights(features: nn.Sequential, path: str | Path) -> None:
    """Load a local torchvision state dict (whole model or ``features`` only) into ``features``.

    Keys may carry a ``features.`` prefix; keys of dropped layers (the last 1x1 conv,
    classifier) are ignored. Raises InputError naming the file when it is missing, not a
    state dict, or lacks weights the truncated backbone needs.
    """
    path = Path(path)
    state = read_torch_file(path, "backbone_weights", "a torch state dict")
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise InputError(f"backbone_weights {path}: expected a state dict, got {type(state).__name__}")
    own = features.state_dict()
    picked = {}
    for key, value in state.items():
        k = key[len("features."):] if key.startswith("features.") else key
        if k in own:
            picked[k] = value
    missing = sorted(set(own) - set(picked))
    if missing:
        raise InputError(f"backbone_weights {path}: {len(missing)} backbone weights missing (first: {missing[0]}); "
                         "is it a torchvision state dict of the configured backbone?")
    for k, v in picked.items():
        if tuple(v.shape) != tuple(own[k].shape):
            raise InputError(f"backbone_weights {path}: {k} has shape {tuple(v.shape)}, expected {tuple(own[k].shape)}")
    features.load_state_dict(picked, strict=True)


def load_pretrained(features: nn.Sequential, backbone: str, weights: str | Path) -> None:
    """Load ``weights`` (``imagenet`` or a local file) into the ``features`` of ``backbone``."""
    if str(weights) == "imagenet":
        weights = imagenet_weights_path(backbone)
    if backbone == "efficientnet_lite0":
        load_efficientnet_lite_weights(features, weights)
    else:
        load_backbone_weights(features, weights)


class Encoder(nn.Module):
    """Backbone + neck + fusion: ``(B, 3, H, W)`` [0, 1] RGB -> ``(feat_fused, feat_wide, fine)`` (see forward).

    Attributes:
        out_channels: channels of ``feat_fused`` (C).
        wide_channels: channels of ``feat_wide`` (C2 = 4 x fusion_channels).
        tap_channels: backbone channels at strides 2, 4, 8, 16, 32.
        stride: 8.
    """

    stride = 8

    def __init__(self, cfg: EncoderConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.tap_indices, self.tap_channels = BACKBONES[cfg.backbone]
        self.backbone = build_backbone(cfg.backbone)
        if cfg.backbone_weights:
            load_pretrained(self.backbone, cfg.backbone, cfg.backbone_weights)
        self.neck = FPNNeck(tuple(self.tap_channels[2:]), cfg.neck_channels)
        self.fusion = MultiScaleFusion(cfg.neck_channels, cfg.fusion_channels, cfg.out_channels, cfg.use_dpc)
        kaiming_init(self.neck)
        kaiming_init(self.fusion)
        self.fine_channels = self.tap_channels[1] if cfg.lift_stride_v == 4 else 0
        if self.fine_channels:
            self.fine_lat = nn.Sequential(nn.Conv2d(self.fine_channels, cfg.out_channels, 1, bias=False),
                                          nn.BatchNorm2d(cfg.out_channels))
            self.fine_smooth = SeparableConv(cfg.out_channels, cfg.out_channels)
            kaiming_init(self.fine_lat)
            kaiming_init(self.fine_smooth)
            nn.init.zeros_(self.fine_smooth[2].weight)  # residual, starts as the upsampled stride-8 map
        self.out_channels = cfg.out_channels
        self.wide_channels = cfg.wide_channels
        mean, std = INPUT_NORMS[cfg.input_norm]
        self.register_buffer("mean", torch.tensor(mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(1, 3, 1, 1), persistent=False)

    def normalise(self, image: torch.Tensor) -> torch.Tensor:
        """The profile's input normalisation (``encoder.input_norm``) of ``(B, 3, H, W)`` RGB in [0, 1]."""
        return (image - self.mean) / self.std

    def backbone_taps(self, image: torch.Tensor) -> dict[int, torch.Tensor]:
        """Backbone features by stride ``{2, 4, 8, 16, 32}`` of ``(B, 3, H, W)`` [0, 1] RGB."""
        x = self.normalise(image)
        taps: dict[int, torch.Tensor] = {}
        strides = (2, 4, 8, 16, 32)
        j = 0
        for i, layer in enumerate(self.backbone):
            x = layer(x)
            if i == self.tap_indices[j]:
                taps[strides[j]] = x
                j += 1
        return taps

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """``image (B, 3, H, W)`` -> ``(feat_fused, feat_wide (B, C2, H/8, W/8), fine)``.

        ``lift_stride_v = 8``: ``feat_fused (B, C, H/8, W/8)``, ``fine`` None. ``lift_stride_v = 4``: ``fine`` is the
        stride-4 tap averaged over column pairs ``(B, C4, H/4, W/8)`` and ``feat_fused (B, C, H/4, W/8)`` =
        ``up(fused8) + smooth(up(fused8) + lat(fine))``, a residual whose BN scale starts at 0 (so a grown checkpoint
        starts from its stride-8 map, bilinearly upsampled); ``feat_wide`` stays at stride 8 (the depth head refines
        with ``fine``).
        """
        taps = self.backbone_taps(image)
        levels = self.neck(taps[8], taps[16], taps[32])
        fused, wide = self.fusion(levels)
        if self.cfg.lift_stride_v == 8:
            return fused, wide, None
        fine = F.avg_pool2d(taps[4], kernel_size=(1, 2), stride=(1, 2))
        up = F.interpolate(fused, size=fine.shape[-2:], mode="bilinear", align_corners=False)
        return up + self.fine_smooth(up + self.fine_lat(fine)), wide, fine


def build_encoder(cfg: EncoderConfig | ModelConfig) -> Encoder:
    """The encoder of a profile (a :class:`ModelConfig` or its :class:`EncoderConfig`)."""
    if isinstance(cfg, ModelConfig):
        cfg = cfg.encoder
    return Encoder(cfg)
