"""Semantic edge snapping of predicted depth: the label's outline pixels take their object's interior depth.

A depth network at a fraction of the image's resolution blurs every depth discontinuity over a few pixels, and
bilinear upsampling to the extract's size widens it: the outline of a person in front of a facade takes a depth
between the two, and so does the facade's rim beside it (docs/extract_depth.md "Object edges"). The FV label knows
where the discontinuity is. For each vertical class (building, vegetation, person, two-wheeler, car, truck: the
flat classes' depth changes along the row by design), a pixel of that class within ``radius_px`` of the class
region's outline takes the depth of the nearest pixel of the region's interior (the region eroded ``radius_px``
times by a 3x3 square), if that pixel is at most ``radius_px + 1.5`` away (OpenCV's 5x5-mask approximation of the
Euclidean distance). A region thinner than ``2 radius_px + 1`` has no interior and keeps its depth. The image border
is not an outline. numpy + OpenCV only.
"""

from __future__ import annotations

import cv2
import numpy as np

from .geometric import VERTICAL_FV

__all__ = ["snap_edges"]


def snap_edges(depth_m: np.ndarray, labels: np.ndarray, radius_px: int,
               classes: tuple[int, ...] = VERTICAL_FV) -> np.ndarray:
    """The depth with every outline pixel of ``classes`` snapped to its region's interior.

    Args:
        depth_m: (H, W) float metres (0 = none; copied, not changed).
        labels: (H, W) integer FV class ids of the same image (other values: no class).
        radius_px: outline width in pixels (0 = a copy of the input).
        classes: FV class ids to snap (default: the vertical classes).
    Returns:
        (H, W) float32 metres.
    """
    if depth_m.shape != labels.shape:
        raise ValueError(f"depth {depth_m.shape} and labels {labels.shape} must have the same (H, W)")
    if radius_px < 0:
        raise ValueError(f"radius_px must be >= 0, got {radius_px}")
    out = np.array(depth_m, dtype=np.float32, copy=True)
    if radius_px == 0:
        return out
    # a pixel has one class and an interior pixel is never an outline pixel, so the interiors read below are never
    # pixels written by an earlier class: no second copy is needed
    kernel = np.ones((3, 3), np.uint8)
    for c in classes:
        region = (labels == c).astype(np.uint8)
        if not region.any():
            continue
        inner = cv2.erode(region, kernel, iterations=int(radius_px))  # the default border does not erode
        if not inner.any():
            continue
        # for every pixel: distance to, and the pixel label of, the nearest interior pixel
        dist, nearest = cv2.distanceTransformWithLabels(1 - inner, cv2.DIST_L2, 5,
                                                        labelType=cv2.DIST_LABEL_PIXEL)
        depth_of = np.zeros(int(nearest.max()) + 1, np.float32)
        depth_of[nearest[inner == 1]] = out[inner == 1]
        rim = (region == 1) & (inner == 0) & (dist <= radius_px + 1.5)
        out[rim] = depth_of[nearest[rim]]
    return out
