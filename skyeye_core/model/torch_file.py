"""Read a torch file on the CPU with errors that name the file (checkpoints and backbone weights)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from ..errors import InputError

__all__ = ["read_torch_file"]


def read_torch_file(path: str | os.PathLike, what: str, expected: str, weights_only: bool = True) -> Any:
    """``torch.load(path)`` on the CPU; InputError ``"<what> <path>: file not found"`` or
    ``"<what> <path>: not <expected> (<torch's first line>)"`` when it cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} {path}: file not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=weights_only)
    except Exception as exc:  # torch raises several types for bad files
        raise InputError(f"{what} {path}: not {expected} ({str(exc).splitlines()[0]})") from None
