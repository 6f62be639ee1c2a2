"""Where the files of one KITTI-360 sequence live (the official folder layout).

::

    ROOT/calibration/perspective.txt, calib_cam_to_pose.txt
    ROOT/data_2d_raw/<seq>/image_00/data_rect/0000000000.png ...   (rectified RGB, 10-digit frame)
    ROOT/data_2d_raw/<seq>/image_00/timestamps.txt
    ROOT/data_2d_semantics/train/<seq>/image_00/semantic/0000000250.png ...   (uint8 label ids)
    ROOT/data_poses/<seq>/poses.txt, cam0_to_world.txt
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from skyeye_core.errors import InputError

__all__ = ["Sequence", "find_sequences", "open_sequence", "list_frames", "png_header", "frame_filename"]


def frame_filename(frame: int) -> str:
    """``0000000042.png`` (10 digits, the KITTI-360 frame file name)."""
    return f"{int(frame):010d}.png"


@dataclass(frozen=True)
class Sequence:
    """Paths of one sequence (``name`` e.g. ``2013_05_28_drive_0000_sync``) under ``root``."""

    root: Path
    name: str

    @property
    def perspective(self) -> Path:
        return self.root / "calibration" / "perspective.txt"

    @property
    def cam_to_pose(self) -> Path:
        return self.root / "calibration" / "calib_cam_to_pose.txt"

    @property
    def image_dir(self) -> Path:
        return self.root / "data_2d_raw" / self.name / "image_00" / "data_rect"

    @property
    def timestamps(self) -> Path:
        return self.root / "data_2d_raw" / self.name / "image_00" / "timestamps.txt"

    @property
    def semantic_dir(self) -> Path:
        return self.root / "data_2d_semantics" / "train" / self.name / "image_00" / "semantic"

    @property
    def poses(self) -> Path:
        return self.root / "data_poses" / self.name / "poses.txt"

    @property
    def cam0_to_world(self) -> Path:
        return self.root / "data_poses" / self.name / "cam0_to_world.txt"


def find_sequences(root: str | Path) -> list[str]:
    """Sequences with an ``image_00/data_rect`` folder under ``root/data_2d_raw`` (sorted)."""
    d = Path(root) / "data_2d_raw"
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if (p / "image_00" / "data_rect").is_dir())


def open_sequence(root: str | Path, name: str) -> Sequence:
    """The sequence ``name`` under ``root``; InputError listing the sequences found otherwise."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: not a directory; expected the KITTI-360 root (with calibration/, data_2d_raw/, data_poses/)")
    seq = Sequence(root, str(name))
    if not seq.image_dir.is_dir():
        found = find_sequences(root)
        listing = ", ".join(found) if found else "none (no data_2d_raw/<seq>/image_00/data_rect folder)"
        raise InputError(f"sequence {name!r} not found: {seq.image_dir} is missing; sequences found under {root}: {listing}")
    return seq


def list_frames(folder: Path) -> dict[int, Path]:
    """``{frame: path}`` of the ``NNNNNNNNNN.png`` files of ``folder`` (empty when it does not exist)."""
    out: dict[int, Path] = {}
    if not folder.is_dir():
        return out
    with os.scandir(folder) as it:
        for e in it:
            n = e.name
            if n.endswith(".png") and n[:-4].isdigit():
                out[int(n[:-4])] = Path(e.path)
    return dict(sorted(out.items()))


def png_header(path: Path) -> tuple[int, int, int, int]:
    """``(width, height, bit depth, colour type)`` from a PNG's IHDR chunk (no decoding)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(26)
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror})") from None
    if len(head) < 26 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise InputError(f"{path}: not a PNG file")
    w, h = struct.unpack(">II", head[16:24])
    return int(w), int(h), int(head[24]), int(head[25])
