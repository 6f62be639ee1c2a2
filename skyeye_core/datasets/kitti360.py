"""KITTI-360 label ids and their SkyEye classes (skyeye-reference.md section 2.7).

The semantic PNGs of KITTI-360 (``data_2d_semantics/train/<seq>/image_00/semantic/*.png``) store the
label ``id`` of the official devkit table (kitti360scripts/helpers/labels.py). SkyEye merges them into
the 10 FV classes of :mod:`skyeye_core.classes`; every other id (void classes, parking, rail track,
guard rail, bridge, tunnel, poles, traffic lights and signs, caravan, trailer, train, stop, lamp,
trash bin, vending machine, box, unknown *) and every value that is no KITTI-360 id becomes 255.

This module is the one place that table lives: the converter (skyeye_ros.kitti360) and any later
tool read it from here.
"""

from __future__ import annotations

import numpy as np

from ..classes import BEV_CLASSES, FV_CLASSES, IGNORE_ID

__all__ = [
    "KITTI360_LABELS",
    "KITTI360_FV_MERGE",
    "KITTI360_TO_FV",
    "kitti360_to_fv",
    "kitti360_label_id",
    "BEV_CATEGORY_ALIASES",
    "bev_id_of_category",
]

# (label id, name) of every KITTI-360 label that appears in the semantic PNGs (ids 0..44).
KITTI360_LABELS: tuple[tuple[int, str], ...] = (
    (0, "unlabeled"), (1, "ego vehicle"), (2, "rectification border"), (3, "out of roi"), (4, "static"),
    (5, "dynamic"), (6, "ground"), (7, "road"), (8, "sidewalk"), (9, "parking"), (10, "rail track"),
    (11, "building"), (12, "wall"), (13, "fence"), (14, "guard rail"), (15, "bridge"), (16, "tunnel"),
    (17, "pole"), (18, "polegroup"), (19, "traffic light"), (20, "traffic sign"), (21, "vegetation"),
    (22, "terrain"), (23, "sky"), (24, "person"), (25, "rider"), (26, "car"), (27, "truck"), (28, "bus"),
    (29, "caravan"), (30, "trailer"), (31, "train"), (32, "motorcycle"), (33, "bicycle"), (34, "garage"),
    (35, "gate"), (36, "stop"), (37, "smallpole"), (38, "lamp"), (39, "trash bin"), (40, "vending machine"),
    (41, "box"), (42, "unknown construction"), (43, "unknown vehicle"), (44, "unknown object"),
)

# SkyEye FV class -> the KITTI-360 label names merged into it (reference section 2.7).
KITTI360_FV_MERGE: dict[str, tuple[str, ...]] = {
    "road": ("road",),
    "sidewalk": ("sidewalk",),
    "building": ("building", "wall", "fence", "garage", "gate"),
    "vegetation": ("vegetation",),
    "terrain": ("terrain",),
    "sky": ("sky",),
    "person": ("person",),
    "two_wheeler": ("rider", "motorcycle", "bicycle"),
    "car": ("car",),
    "truck": ("truck", "bus"),
}

_ID_OF_NAME = {name: i for i, name in KITTI360_LABELS}


def kitti360_label_id(name: str) -> int:
    """KITTI-360 label id of a label name (ValueError naming the valid names otherwise)."""
    if name not in _ID_OF_NAME:
        raise ValueError(f"unknown KITTI-360 label {name!r}; expected one of {sorted(_ID_OF_NAME)}")
    return _ID_OF_NAME[name]


def _build_lut() -> np.ndarray:
    lut = np.full(256, IGNORE_ID, dtype=np.uint8)
    for fv_name, names in KITTI360_FV_MERGE.items():
        for n in names:
            lut[_ID_OF_NAME[n]] = FV_CLASSES.index(fv_name)
    lut.setflags(write=False)
    return lut


# Lookup table over all 256 uint8 values: KITTI-360 label id -> FV id (255 = ignore).
KITTI360_TO_FV: np.ndarray = _build_lut()


def kitti360_to_fv(label_ids: np.ndarray) -> np.ndarray:
    """Map a KITTI-360 semantic label image (any shape, uint8 ids) to FV ids (uint8, 255 = ignore).

    Raises ValueError for a non-integer array or values outside 0..255 (a 16-bit PNG is not a semantic PNG).
    """
    a = np.asarray(label_ids)
    if a.dtype.kind not in "iu":
        raise ValueError(f"KITTI-360 labels have dtype {a.dtype}; expected integer label ids")
    if a.dtype != np.uint8:
        if a.size and (a.min() < 0 or a.max() > 255):
            raise ValueError(f"KITTI-360 label ids must lie in 0..255, found {int(a.min())}..{int(a.max())}")
        a = a.astype(np.uint8)
    if a.ndim == 2 and a.size:
        import cv2  # table lookup ~8x faster than numpy fancy indexing on a 1408x376 image

        return cv2.LUT(np.ascontiguousarray(a), KITTI360_TO_FV)
    return KITTI360_TO_FV[a]


# BEV category names of a KITTI-360 BEV release (metadata_ortho.bin) -> SkyEye BEV class. Names are
# compared lower-case with '-', ' ' and '_' removed; a name not listed here becomes 255.
BEV_CATEGORY_ALIASES: dict[str, str] = {
    "road": "road", "sidewalk": "sidewalk", "building": "building", "wall": "building", "fence": "building",
    "terrain": "terrain", "person": "person", "pedestrian": "person", "twowheeler": "two_wheeler",
    "2wheeler": "two_wheeler", "bicycle": "two_wheeler", "motorcycle": "two_wheeler", "rider": "two_wheeler",
    "cyclist": "two_wheeler", "car": "car", "truck": "truck", "bus": "truck",
}


def bev_id_of_category(name: str) -> int:
    """SkyEye BEV id of a BEV category name of a KITTI-360 BEV release (255 when it is not a BEV class)."""
    key = "".join(ch for ch in str(name).lower() if ch not in "-_ ")
    cls = BEV_CATEGORY_ALIASES.get(key)
    return BEV_CLASSES.index(cls) if cls is not None else IGNORE_ID
