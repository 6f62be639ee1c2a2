"""Writing an extract directory: staged in ``DIR.partial``, renamed to ``DIR`` when complete.

* Frame files are written atomically (``skyeye_core.data.files``), so a file that exists in
  the staging directory is complete: a rerun with the same inputs and options (same
  *fingerprint*) skips them (resume).
* ``manifest.json``, ``frames.jsonl`` and ``windows.json`` are written last, then the staging
  directory is renamed to ``DIR``: a crash or a full disk never leaves a ``DIR`` that looks
  complete but is not.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry import tensor_to_picture
from .extract import KINDS, FrameRecord, frame_filename, frame_to_json
from .files import atomic_write_bytes, atomic_write_json, write_depth_png, write_label_png, write_rgb_png
from .windows import Window, WindowConfig, windows_to_json

__all__ = ["ExtractWriter", "STAGING_SUFFIX", "FINGERPRINT_FILE"]

STAGING_SUFFIX = ".partial"
FINGERPRINT_FILE = "fingerprint.json"


class ExtractWriter:
    """Stage frame files and publish the extract.

    Args:
        out: final extract directory (must not exist unless ``overwrite``).
        fingerprint: JSON-able description of inputs + options; a staging directory left by a
            run with a different fingerprint is refused rather than mixed.
        overwrite: replace an existing ``out``.
        png_compression: zlib level of the PNGs.
    Attributes:
        complete: ``out`` already holds a finished extract with the same fingerprint.
    """

    def __init__(self, out: str | Path, fingerprint: dict, overwrite: bool = False, png_compression: int = 1):
        self.out = Path(out)
        self.staging = self.out.with_name(self.out.name + STAGING_SUFFIX)
        self.fingerprint = json.loads(json.dumps(fingerprint))
        self.level = int(png_compression)
        self.complete = False
        if self.out.exists():
            prev = self._read_fp(self.out / "manifest.json", key="fingerprint")
            if prev == self.fingerprint and not overwrite:
                self.complete = True
                return
            if not overwrite:
                raise InputError(f"{self.out}: already exists (from other inputs or options); pass --overwrite or choose another --out")
        if self.staging.exists():
            prev = self._read_fp(self.staging / FINGERPRINT_FILE)
            if prev != self.fingerprint:
                raise InputError(
                    f"{self.staging}: unfinished extract from a different run (other bags or options); delete it or rerun with the same arguments"
                )
        else:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.staging.mkdir()
            atomic_write_json(self.staging / FINGERPRINT_FILE, self.fingerprint)
        for d, _ in KINDS.values():
            if d in ("depth_pred", "pseudolabels"):
                continue
            (self.staging / d).mkdir(exist_ok=True)

    @classmethod
    def is_complete(cls, out: str | Path, fingerprint: dict) -> bool:
        """``out`` holds a finished extract written with ``fingerprint`` (nothing to redo)."""
        prev = cls._read_fp(Path(out) / "manifest.json", key="fingerprint")
        return prev is not None and prev == json.loads(json.dumps(fingerprint))

    @staticmethod
    def _read_fp(path: Path, key: str | None = None):
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            return None
        return d.get(key) if key else d

    # ---- frame files ----------------------------------------------------------
    def staged(self, kind: str, index: int) -> Path:
        return self.staging / frame_filename(kind, index)

    def exists(self, kind: str, index: int) -> bool:
        """The frame file is already complete (resume)."""
        return self.staged(kind, index).is_file()

    def write_rgb(self, index: int, rgb: np.ndarray) -> None:
        """(H, W, 3) uint8 RGB."""
        write_rgb_png(self.staged("rgb", index), rgb, self.level)

    def write_fv_semantic(self, index: int, labels: np.ndarray) -> None:
        """(H, W) uint8 FV class ids."""
        write_label_png(self.staged("fv_semantic", index), labels, self.level)

    def write_depth_gt(self, index: int, depth_m: np.ndarray) -> None:
        """(H, W) metres (0/NaN = none)."""
        write_depth_png(self.staged("depth_gt", index), depth_m, self.level)

    def write_bev_gt(self, index: int, bev_zx: np.ndarray) -> None:
        """(Z, X) uint8 tensor view; stored in the picture view."""
        write_label_png(self.staged("bev_gt", index), tensor_to_picture(np.asarray(bev_zx, np.uint8)), self.level)

    # ---- publish --------------------------------------------------------------
    def finish(self, manifest: dict, frames: list[FrameRecord], windows: list[Window], window_cfg: WindowConfig,
               frame_K: dict[int, np.ndarray] | None = None, owned: range | None = None) -> Path:
        """Check every listed file exists, write the metadata and rename staging -> out.

        ``owned``: for a shard, the frame indices whose files it wrote (the others are checked
        at merge time).
        """
        frame_K = frame_K or {}
        for f in frames:
            if owned is not None and f.index not in owned:
                continue
            for kind, present in f.has.items():
                if present and not self.exists(kind, f.index):
                    raise OSError(f"{self.staged(kind, f.index)}: missing after extraction (interrupted?); rerun to resume")
        manifest = dict(manifest, fingerprint=self.fingerprint)
        lines = "".join(json.dumps(frame_to_json(f, frame_K.get(f.index))) + "\n" for f in frames)
        atomic_write_bytes(self.staging / "frames.jsonl", lines.encode())
        atomic_write_json(self.staging / "windows.json", windows_to_json(windows, window_cfg), indent=None)
        atomic_write_json(self.staging / "manifest.json", manifest)
        if self.out.exists():
            old = self.out.with_name(self.out.name + ".old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(self.out, old)
            os.replace(self.staging, self.out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.staging, self.out)
        (self.out / FINGERPRINT_FILE).unlink(missing_ok=True)
        return self.out
