"""Write-temp-then-rename: a file appears complete or not at all (never half-written).

* :func:`atomic_path`: context manager yielding a temporary sibling path for writers that take a
  path (``torch.save``, ``onnx.save``, ``np.save``); renamed onto the target when the block
  completes, removed when it raises.
* :func:`atomic_write_bytes`, :func:`atomic_write_text`, :func:`atomic_write_json`: the same for
  data already in memory.

The temporary name is ``.<name>.<pid>.tmp`` in the target's directory (same file system, so the
rename is atomic); the parent directory is created when missing.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "atomic_write_json"]


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary sibling of ``path``; rename it onto ``path`` when the block succeeds.

    The writer inside the block must create the temporary file; when the block raises (or
    leaves no file), the target is untouched and the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary sibling and a rename."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """UTF-8 ``text`` written atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> None:
    """``obj`` as JSON (plus a final newline) written atomically."""
    atomic_write_bytes(path, (json.dumps(obj, indent=indent) + "\n").encode("utf-8"))
