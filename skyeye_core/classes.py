"""FV and BEV class tables, palettes, the FV->BEV map and the static/dynamic split.

Ids follow skyeye-reference.md section 2.7 (KITTI-360 merged trainIds). Label images store
these ids; 255 = ignore / unknown.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "IGNORE_ID",
    "FV_CLASSES",
    "BEV_CLASSES",
    "FV_PALETTE",
    "BEV_PALETTE",
    "FV_TO_BEV",
    "FV_CLASS_WEIGHTS",
    "BEV_CLASS_WEIGHTS",
    "BEV_STATIC",
    "BEV_DYNAMIC",
    "FV_SKY",
    "FV_VEGETATION",
    "fv_to_bev",
    "colorize",
    "fv_id",
    "bev_id",
]

IGNORE_ID = 255

FV_CLASSES: tuple[str, ...] = (
    "road", "sidewalk", "building", "vegetation", "terrain", "sky",
    "person", "two_wheeler", "car", "truck",
)
BEV_CLASSES: tuple[str, ...] = ("road", "sidewalk", "building", "terrain", "person", "two_wheeler", "car", "truck")

FV_SKY = FV_CLASSES.index("sky")
FV_VEGETATION = FV_CLASSES.index("vegetation")

# Cityscapes-style colours (RGB) so pictures read like the paper's figures.
_COLOURS = {
    "road": (128, 64, 128),
    "sidewalk": (244, 35, 232),
    "building": (70, 70, 70),
    "vegetation": (107, 142, 35),
    "terrain": (152, 251, 152),
    "sky": (70, 130, 180),
    "person": (220, 20, 60),
    "two_wheeler": (119, 11, 32),
    "car": (0, 0, 142),
    "truck": (0, 0, 70),
}
IGNORE_COLOUR = (0, 0, 0)

FV_PALETTE = np.array([_COLOURS[n] for n in FV_CLASSES], dtype=np.uint8)  # (10, 3) RGB
BEV_PALETTE = np.array([_COLOURS[n] for n in BEV_CLASSES], dtype=np.uint8)  # (8, 3) RGB

# Lookup table over all 256 uint8 values: FV id -> BEV id, vegetation/sky/ignore -> 255.
FV_TO_BEV = np.full(256, IGNORE_ID, dtype=np.uint8)
for _i, _name in enumerate(FV_CLASSES):
    if _name in BEV_CLASSES:
        FV_TO_BEV[_i] = BEV_CLASSES.index(_name)

FV_CLASS_WEIGHTS = np.array([2.5539, 3.8968, 1.9405, 1.7729, 5.6612, 3.6329, 29.7894, 24.0978, 3.7109, 8.2586])
BEV_CLASS_WEIGHTS = np.delete(FV_CLASS_WEIGHTS, [FV_VEGETATION, FV_SKY])

BEV_STATIC: tuple[int, ...] = tuple(BEV_CLASSES.index(n) for n in ("road", "sidewalk", "building", "terrain"))
BEV_DYNAMIC: tuple[int, ...] = tuple(BEV_CLASSES.index(n) for n in ("person", "two_wheeler", "car", "truck"))


def fv_id(name: str) -> int:
    """FV id of a class name (ValueError naming the valid names otherwise)."""
    if name not in FV_CLASSES:
        raise ValueError(f"unknown FV class {name!r}; expected one of {FV_CLASSES}")
    return FV_CLASSES.index(name)


def bev_id(name: str) -> int:
    """BEV id of a class name (ValueError naming the valid names otherwise)."""
    if name not in BEV_CLASSES:
        raise ValueError(f"unknown BEV class {name!r}; expected one of {BEV_CLASSES}")
    return BEV_CLASSES.index(name)


def fv_to_bev(fv_labels: np.ndarray) -> np.ndarray:
    """Map an FV label array (any shape, uint8 ids) to BEV ids (255 for vegetation/sky/ignore)."""
    return FV_TO_BEV[np.asarray(fv_labels, dtype=np.uint8)]


def colorize(labels: np.ndarray, palette: np.ndarray, ignore_rgb: tuple[int, int, int] = IGNORE_COLOUR) -> np.ndarray:
    """Colour a label array (H, W) of ids with ``palette`` (N, 3) -> RGB uint8 (H, W, 3).

    Ids outside the palette (255 included) get ``ignore_rgb``.
    """
    lut = np.tile(np.array(ignore_rgb, dtype=np.uint8), (256, 1))
    lut[: len(palette)] = palette
    return lut[np.asarray(labels, dtype=np.uint8)]
