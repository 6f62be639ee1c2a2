"""Export a :class:`~skyeye_core.model.skyeye.SkyEyeNet` to the ONNX contract of DESIGN.md section 4.

Graph inputs: ``image`` uint8 ``(1, H, W, 3)`` RGB and ``intrinsics`` float32 ``(1, 3, 3)`` in pixels
of that image, H and W dynamic (65 ... 4096 / 8192 px; multiples of 32 keep the feature grid exact). Inside: ``/ 255``, the ImageNet normalisation (in the encoder),
the network, softmax over classes. Outputs: ``bev_classes`` uint8 ``(1, Z, X)``,
``bev_confidence`` float32 ``(1, Z, X)`` (softmax probability of the chosen class) and, with
``with_logits``, ``bev_logits`` float32 ``(1, C, Z, X)``; tensor view. ``metadata_props['skyeye']``
holds :class:`ModelMetadata` JSON. The file is written to a temporary sibling and renamed.

Exporter: ``torch.onnx.export(dynamo=True)`` (torch.export + onnxscript), opset 20, the first
opset whose GridSample takes 5-D inputs (the depth-distribution lookup is a 3-D grid_sample).
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import warnings
from pathlib import Path

import torch
from torch import nn

from ..atomic import atomic_path
from ..config import config_to_dict
from ..model.config import default_intrinsics
from .metadata import METADATA_KEY, ModelMetadata

__all__ = ["ONNX_OPSET", "BevExportGraph", "export", "export_onnx", "default_intrinsics", "metadata_for"]

ONNX_OPSET = 20
MIN_DYNAMIC_SIZE = 65  # smallest image height/width the dynamic graph accepts


class BevExportGraph(nn.Module):
    """``(image uint8 (1, H, W, 3), intrinsics (1, 3, 3))`` -> ``(bev_classes, bev_confidence[, bev_logits])``."""

    def __init__(self, net: nn.Module, with_logits: bool = False) -> None:
        super().__init__()
        self.net = net
        self.with_logits = with_logits

    def forward(self, image: torch.Tensor, intrinsics: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x = image.permute(0, 3, 1, 2).to(torch.float32) * (1.0 / 255.0)
        lifted = self.net.lift(x, intrinsics.to(torch.float32))
        logits = self.net.bev_logits(lifted.voxels)
        # max softmax probability without a softmax over axis 1 (slow in ONNX Runtime):
        # p_max = 1 / sum_c exp(l_c - l_max)
        top, cls = logits.max(dim=1, keepdim=True)
        conf = torch.reciprocal(torch.exp(logits - top).sum(dim=1))
        cls = cls.squeeze(1)
        outs = (cls.to(torch.uint8), conf)
        return outs + (logits,) if self.with_logits else outs


def metadata_for(net: nn.Module, with_logits: bool = False, extra: dict | None = None) -> ModelMetadata:
    """The :class:`ModelMetadata` of ``net`` (its profile's grid, image size, name)."""
    cfg = net.cfg
    outputs = ("bev_classes", "bev_confidence") + (("bev_logits",) if with_logits else ())
    ex = {"opset": ONNX_OPSET, "profile_config": config_to_dict(cfg)}
    ex.update(extra or {})
    return ModelMetadata(grid=cfg.grid, image_wh=tuple(cfg.image_wh), profile=cfg.name,
                         camera_height_m=float(cfg.camera_height_m), outputs=outputs, extra=ex)


def export_onnx(net: nn.Module, out_path: str | os.PathLike, image_wh: tuple[int, int] | None = None,
                with_logits: bool = False, dynamic: bool = True, extra: dict | None = None) -> Path:
    """Export ``net`` (a SkyEyeNet, in eval mode for the export) to ``out_path``.

    Args:
        net: the network; a copy is exported, ``net`` itself is not modified.
        out_path: ``.onnx`` file to write (parent created; replaced atomically).
        image_wh: (W, H) of the example input; default the profile's ``image_wh``.
        with_logits: also output ``bev_logits``.
        dynamic: image height/width as dynamic axes (else fixed to ``image_wh``).
        extra: more entries for ``ModelMetadata.extra`` (e.g. the checkpoint path).
    Returns:
        The written path.
    """
    import onnx

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    w, h = image_wh or net.cfg.image_wh
    if dynamic and min(w, h) < MIN_DYNAMIC_SIZE:
        raise ValueError(f"export example size {w}x{h}: both sides must be >= {MIN_DYNAMIC_SIZE} px for a dynamic graph")
    model = copy.deepcopy(net).to("cpu").eval()
    graph = BevExportGraph(model, with_logits).eval()
    image = torch.randint(0, 256, (1, h, w, 3), dtype=torch.uint8)
    K = torch.tensor(default_intrinsics((w, h)), dtype=torch.float32)[None]
    names = ["bev_classes", "bev_confidence"] + (["bev_logits"] if with_logits else [])
    shapes = None
    if dynamic:
        # >= 65 px: the stride-64 level (P6) must be wider than 1, or torch.export specialises it to 1.
        dim_h = torch.export.Dim("height", min=MIN_DYNAMIC_SIZE, max=4096)
        dim_w = torch.export.Dim("width", min=MIN_DYNAMIC_SIZE, max=8192)
        shapes = {"image": {1: dim_h, 2: dim_w}, "intrinsics": None}
    with atomic_path(out_path) as tmp:
        log = io.StringIO()  # the exporter prints progress lines; keep them off the CLI's stdout
        with warnings.catch_warnings(), torch.no_grad(), contextlib.redirect_stdout(log):
            warnings.simplefilter("ignore")
            program = torch.onnx.export(
                graph, (image, K), None, dynamo=True, input_names=["image", "intrinsics"], output_names=names,
                opset_version=ONNX_OPSET, dynamic_shapes=shapes, external_data=False, verbose=False,
            )
        proto = program.model_proto
        meta = metadata_for(net, with_logits, extra)
        del proto.metadata_props[:]
        entry = proto.metadata_props.add()
        entry.key, entry.value = METADATA_KEY, meta.to_json()
        onnx.save(proto, str(tmp))
    return out_path


def export(checkpoint: str | os.PathLike | None, out: str | os.PathLike, profile: str | None = None,
           image_wh: tuple[int, int] | None = None, with_logits: bool = False, random_init: bool = False,
           seed: int = 0) -> Path:
    """``skyeye export``: a checkpoint (or a random-init network of ``profile``) -> ONNX file.

    Args:
        checkpoint: a :func:`~skyeye_core.model.checkpoint.save_checkpoint` file; None with ``random_init``.
        out: the ``.onnx`` path.
        profile: profile name/YAML; required with ``random_init``; with a checkpoint it must
            match the checkpoint's profile name when given.
        image_wh: (W, H) of the example input (the graph is dynamic in H, W anyway); default the profile's.
        with_logits: add the ``bev_logits`` output.
        random_init: export an untrained network (weights seeded by ``seed``, BatchNorm statistics
            calibrated on noise images) for tests and timing.
    """
    from ..errors import InputError
    from ..model.checkpoint import load_checkpoint
    from ..model.config import load_profile
    from ..model.skyeye import SkyEyeNet, calibrate_batchnorm

    if (checkpoint is None) == (not random_init):
        raise InputError("give either a CHECKPOINT or --random-init (not both)")
    if image_wh is not None and (image_wh[0] % 32 or image_wh[1] % 32 or min(image_wh) < MIN_DYNAMIC_SIZE):
        raise InputError(f"--size {image_wh[0]}x{image_wh[1]}: width and height must be multiples of 32, "
                         f">= {MIN_DYNAMIC_SIZE}")
    extra: dict = {}
    if random_init:
        if not profile:
            raise InputError("--random-init needs --profile (paper, lite or a YAML file)")
        torch.manual_seed(seed)
        net = SkyEyeNet(load_profile(profile))
        w, h = image_wh or net.cfg.image_wh
        gen = torch.Generator().manual_seed(seed)
        images = torch.rand(2, 3, h, w, generator=gen)
        K = torch.tensor(default_intrinsics((w, h)), dtype=torch.float32).expand(2, 3, 3)
        calibrate_batchnorm(net, images, K)
        extra["weights"] = f"random-init seed {seed}"
    else:
        net, _ = load_checkpoint(checkpoint)
        if profile and profile != net.cfg.name and not Path(profile).is_file():
            raise InputError(f"checkpoint {checkpoint}: profile is {net.cfg.name!r}, not --profile {profile!r}")
        extra["weights"] = f"checkpoint {Path(checkpoint).name}"
    return export_onnx(net, out, image_wh=image_wh, with_logits=with_logits, extra=extra)
