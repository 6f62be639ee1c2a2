"""BEV ground truth of the SkyEye / PanopticBEV KITTI-360 BEV release -> the BEV tensor view.

Layout of the release (skyeye-reference.md sections 1.4 and 5): ``bev_msk/bev_ortho/<seq>;<frame>.png``
(frame = 10 digits), 768 rows x 704 columns of 25/336 m (the paper grid), **sideways**: row r is the
lateral index (row 0 = 28.57 m to the left), column c the forward distance (column 0 at the camera).
The PNG stores a segment id per cell; ``metadata_ortho.bin`` (MessagePack) gives, for each image
id, ``cat[segment id]`` = the category index (255 = void) and, under ``meta.categories``, the category
names. Category names map onto the SkyEye BEV classes with
:func:`skyeye_core.datasets.kitti360.bev_id_of_category`. Without a metadata file the PNG values are
taken as SkyEye BEV ids (0..7, anything else = unknown).

Tensor view: ``tensor[z, x] = sideways[x, z]``, a transpose (:func:`sideways_to_tensor`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from skyeye_core.classes import BEV_CLASSES, IGNORE_ID
from skyeye_core.datasets.kitti360 import bev_id_of_category
from skyeye_core.errors import InputError
from skyeye_core.geometry import PAPER_GRID

from .msgpack_read import unpackb

__all__ = ["BevRelease", "sideways_to_tensor", "tensor_to_sideways", "SIDEWAYS_SHAPE"]

SIDEWAYS_SHAPE = (PAPER_GRID.bev_shape_zx[1], PAPER_GRID.bev_shape_zx[0])  # (768 lateral rows, 704 forward cols)
_MSK_DIR = ("bev_msk", "bev_ortho")
_META = "metadata_ortho.bin"


def sideways_to_tensor(sideways: np.ndarray) -> np.ndarray:
    """Sideways mask ``(X rows, Z cols)`` -> BEV tensor view ``(Z, X)`` (z = 0 nearest, x = 0 left)."""
    return np.ascontiguousarray(np.asarray(sideways).T)


def tensor_to_sideways(bev_zx: np.ndarray) -> np.ndarray:
    """Inverse of :func:`sideways_to_tensor` (fixtures write release masks with it)."""
    return np.ascontiguousarray(np.asarray(bev_zx).T)


class BevRelease:
    """The BEV masks of one sequence in a KITTI-360 BEV release folder.

    Args:
        path: the release root (holding ``bev_msk/bev_ortho/``) or the ``bev_ortho`` folder itself.
        sequence: e.g. ``2013_05_28_drive_0000_sync``.
    """

    def __init__(self, path: str | Path, sequence: str) -> None:
        path = Path(path)
        if (path / _MSK_DIR[0] / _MSK_DIR[1]).is_dir():
            self.root, self.mask_dir = path, path / _MSK_DIR[0] / _MSK_DIR[1]
        elif path.is_dir():
            self.root, self.mask_dir = path.parent.parent, path
        else:
            raise InputError(f"--bev-gt {path}: not a directory; expected the KITTI-360 BEV release root "
                             "(with bev_msk/bev_ortho/) or its bev_ortho folder")
        self.sequence = sequence
        prefix = f"{sequence};"
        self.masks: dict[int, Path] = {}
        with os.scandir(self.mask_dir) as it:
            for e in it:
                if e.name.startswith(prefix) and e.name.endswith(".png"):
                    stem = e.name[len(prefix):-4]
                    if stem.isdigit():
                        self.masks[int(stem)] = Path(e.path)
        self.meta_path = self.root / _META if (self.root / _META).is_file() else None
        self._cat: dict[str, list] = {}
        self.category_map: dict[str, int] = {}
        self._cat_lut = None
        if self.meta_path is not None:
            self._load_meta()

    def _load_meta(self) -> None:
        doc = unpackb(self.meta_path.read_bytes(), str(self.meta_path))
        if not isinstance(doc, dict) or "images" not in doc:
            raise InputError(f"{self.meta_path}: expected a map with 'meta' and 'images' (KITTI-360 BEV metadata)")
        names = (doc.get("meta") or {}).get("categories")
        if names:
            self.category_map = {str(n): bev_id_of_category(str(n)) for n in names}
            lut = np.full(256, IGNORE_ID, dtype=np.uint8)
            for i, n in enumerate(names[:255]):
                lut[i] = self.category_map[str(n)]
        else:  # no names: category indices are the BEV ids
            lut = np.full(256, IGNORE_ID, dtype=np.uint8)
            lut[: len(BEV_CLASSES)] = np.arange(len(BEV_CLASSES))
        self._cat_lut = lut
        prefix = f"{self.sequence};"
        for img in doc["images"]:
            if isinstance(img, dict) and str(img.get("id", "")).startswith(prefix):
                self._cat[str(img["id"])] = list(img.get("cat") or [])

    def __len__(self) -> int:
        return len(self.masks)

    def check(self, frames) -> int:
        """Check the masks of ``frames`` before converting (PNG header size, a metadata entry); returns how many exist."""
        from .layout import png_header

        n = 0
        for f in frames:
            p = self.masks.get(int(f))
            if p is None:
                continue
            w, h, _, _ = png_header(p)
            if w != SIDEWAYS_SHAPE[1] or h < SIDEWAYS_SHAPE[0]:
                raise InputError(f"{p}: {h} rows x {w} columns; expected the sideways layout "
                                 f"{SIDEWAYS_SHAPE[0]} x {SIDEWAYS_SHAPE[1]}")
            if self._cat_lut is not None and f"{self.sequence};{p.stem.split(';', 1)[1]}" not in self._cat:
                raise InputError(f"{self.meta_path}: no entry for image {p.stem}; expected one per mask in {self.mask_dir}")
            n += 1
        return n

    def has(self, frame: int) -> bool:
        return int(frame) in self.masks

    def tensor(self, frame: int) -> np.ndarray:
        """(Z, X) = (704, 768) uint8 BEV ids (255 unknown) of ``frame`` in the tensor view."""
        import cv2

        p = self.masks[int(frame)]
        m = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if m is None or m.ndim != 2:
            raise InputError(f"{p}: not a single-channel PNG; expected a BEV mask of segment or class ids")
        if m.shape[1] != SIDEWAYS_SHAPE[1] or m.shape[0] < SIDEWAYS_SHAPE[0]:
            raise InputError(f"{p}: {m.shape[0]} rows x {m.shape[1]} columns; expected the sideways layout "
                             f"{SIDEWAYS_SHAPE[0]} x {SIDEWAYS_SHAPE[1]}")
        m = m[: SIDEWAYS_SHAPE[0]]  # the official loader keeps rows 0..767 (bev_crop) and every column
        if self._cat_lut is not None:
            key = f"{self.sequence};{p.stem.split(';', 1)[1]}"
            if key not in self._cat:
                raise InputError(f"{self.meta_path}: no entry for image {key}; expected one per mask in {self.mask_dir}")
            cat = np.asarray(self._cat[key], dtype=np.int64)
            seg_lut = np.full(max(int(m.max()) + 1, len(cat), 1), IGNORE_ID, dtype=np.uint8)
            valid = (cat >= 0) & (cat < 255)
            seg_lut[: len(cat)][valid] = self._cat_lut[cat[valid]]
            sem = seg_lut[m]
        else:
            lut = np.full(max(int(m.max()) + 1, 256), IGNORE_ID, dtype=np.uint8)
            lut[: len(BEV_CLASSES)] = np.arange(len(BEV_CLASSES))
            sem = lut[m]
        return sideways_to_tensor(sem)
