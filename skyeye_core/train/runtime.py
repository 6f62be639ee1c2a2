"""Where and how a training process runs: device, torchrun/DDP, precision, memory format.

* Distributed: under ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) the process group is
  initialised from the environment: NCCL on CUDA (one GPU per ``LOCAL_RANK``, BatchNorm converted
  to SyncBatchNorm), gloo on CPU. One plain process needs nothing.
* Precision: ``bf16`` = bf16 autocast of the whole forward; ``bf16_3d`` = only the 3-D voxel
  refinement (Conv3d) in bf16, the 2-D encoder in fp32 (on CPU oneDNN runs a bf16 NDHWC Conv3d
  ~8x faster than fp32 with AMX, but bf16 depthwise 2-D convs ~4x *slower* than fp32
  channels-last); ``auto`` = ``bf16`` on CUDA, ``bf16_3d`` on CPUs with AMX / AVX512-BF16, else
  ``fp32``. Weights, optimizer state, geometry and losses stay fp32.
* ``channels_last``: the 2-D convs in NHWC and the 3-D refinement in NDHWC (oneDNN's fast path
  for bf16 Conv3d); inputs of the refinement are converted by a forward pre-hook, the model code
  and the ONNX export are unchanged.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

__all__ = ["Runtime", "setup_runtime", "cpu_has_bf16", "resolve_precision", "autocast_dtype", "autocast_refine", "autocast",
           "apply_channels_last", "pick_threads", "teardown"]


@dataclass
class Runtime:
    """Process placement: ``world`` processes, this one is ``rank`` on ``device``."""

    device: torch.device
    world: int = 1
    rank: int = 0
    local_rank: int = 0
    distributed: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0


def cpu_has_bf16() -> bool:
    """True when /proc/cpuinfo lists AMX-BF16 or AVX512-BF16."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return " amx_bf16" in flags or " avx512_bf16" in flags


def setup_runtime(device: str = "auto") -> Runtime:
    """Initialise the process group under torchrun and pick the device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    use_cuda = device == "cuda" or (device == "auto" and torch.cuda.is_available())
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device cuda: no CUDA device is available")
    dev = torch.device("cuda", local % max(1, torch.cuda.device_count())) if use_cuda else torch.device("cpu")
    if use_cuda:
        torch.cuda.set_device(dev)
    distributed = world > 1
    if distributed and not torch.distributed.is_initialized():
        torch.distributed.init_process_group(backend="nccl" if use_cuda else "gloo")
    return Runtime(dev, world, rank, local, distributed)


def pick_threads(requested: int) -> int:
    """Torch threads for ``num_threads``: ``requested`` when > 0; 0 = all cores when the machine is
    idle at start (1-minute load average below half a core), else 1 per process.

    On a shared CPU box a 2-thread oneDNN step next to other busy processes spins on its barriers
    and runs 10-30x slower than one thread (measured: 16 s vs 0.6 s per lite step), so ``0`` only
    takes every core when nobody else is using them.
    """
    if requested > 0:
        return int(requested)
    cores = os.cpu_count() or 1
    world = int(os.environ.get("LOCAL_WORLD_SIZE", os.environ.get("WORLD_SIZE", "1")))
    per_proc = max(1, cores // max(1, world))
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = 0.0
    return per_proc if load < 0.5 else 1


def teardown(rt: Runtime) -> None:
    """Destroy the process group this module created."""
    if rt.distributed and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()


def resolve_precision(precision: str, device: torch.device) -> str:
    """``fp32``, ``bf16`` or ``bf16_3d`` for a ``precision`` setting on ``device``."""
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16_3d" if cpu_has_bf16() else "fp32"


def autocast_dtype(mode: str) -> torch.dtype | None:
    """The dtype of the autocast around the whole forward (None: none)."""
    return torch.bfloat16 if mode == "bf16" else None


def autocast_refine(net: nn.Module, device: torch.device) -> None:
    """Run ``net.refine`` (the 3-D convs) under bf16 autocast, returning fp32 (``bf16_3d``).

    Overrides the module's ``forward`` on the instance: the state dict and hooks are unchanged."""
    refine = net.refine
    inner = refine.forward

    def forward(*args, **kwargs):
        with torch.autocast(device.type, dtype=torch.bfloat16):
            return inner(*args, **kwargs).float()

    refine.forward = forward


def autocast(device: torch.device, dtype: torch.dtype | None):
    """Autocast context for ``dtype`` on ``device`` (a no-op context for fp32)."""
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=dtype)


def _to_ndhwc(module: nn.Module, args: tuple) -> tuple:
    return (args[0].contiguous(memory_format=torch.channels_last_3d),) + tuple(args[1:])


def apply_channels_last(net: nn.Module) -> None:
    """NHWC for 4-D conv weights, NDHWC for the 3-D refinement and its input (in place)."""
    for m in net.modules():
        if isinstance(m, nn.Conv2d):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)
        elif isinstance(m, nn.Conv3d):
            m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last_3d)
    refine = getattr(net, "refine", None)
    if refine is not None and not getattr(refine, "_skyeye_ndhwc", False):
        refine.register_forward_pre_hook(_to_ndhwc)
        refine._skyeye_ndhwc = True
