"""Read a torch file on the CPU with errors that name the file (checkpoints and backbone weights)."""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path
from typing import Any

import torch

from ..errors import InputError

__all__ = ["read_torch_file", "sha256_of"]


def sha256_of(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_torch_file(path: str | os.PathLike, what: str, expected: str, weights_only: bool = True,
                    trusted_sha256: str | None = None) -> Any:
    """``torch.load(path)`` on the CPU; InputError ``"<what> <path>: file not found"`` or
    ``"<what> <path>: not <expected> (<torch's first line>)"`` when it cannot be read.

    Files in torch's legacy (pre-1.6, not zip) format cannot be read with ``weights_only=True`` by recent torch
    (2.16: "Cannot use weights_only=True with a checkpoint that is not in the zipfile format"). Such a file is read
    with the full unpickler only when its sha256 is ``trusted_sha256`` (a file a registry package ships, whose
    digest this project pins); any other legacy file gets an InputError saying how to re-save it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} {path}: file not found")
    if weights_only and not zipfile.is_zipfile(path):
        digest = sha256_of(path)
        if trusted_sha256 is not None and digest == trusted_sha256:
            weights_only = False  # the pinned file of a registry package: trusted like its code
        elif trusted_sha256 is not None:
            raise InputError(f"{what} {path}: sha256 {digest[:16]}..., expected {trusted_sha256[:16]}... (the file "
                             "its package ships); reinstall the package")
        else:
            raise InputError(f"{what} {path}: torch's legacy (pre-1.6) format, which torch {torch.__version__} reads "
                             "only with the unsafe unpickler; if you trust the file, re-save it: "
                             "torch.save(torch.load(OLD, weights_only=False), NEW)")
    try:
        return torch.load(path, map_location="cpu", weights_only=weights_only)
    except Exception as exc:  # torch raises several types for bad files
        raise InputError(f"{what} {path}: not {expected} ({str(exc).splitlines()[0]})") from None
