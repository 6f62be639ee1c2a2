"""Resize a frame to the model's input size and rescale its intrinsics (no rclpy).

The model was trained at ``ModelMetadata.image_wh``; the node feeds it exactly that size.
Intrinsics follow the resize with :func:`skyeye_core.geometry.resize_intrinsics` (pixel-centre
aware). A differing aspect ratio is allowed (fx and fy scale independently) but distorts the
picture the network sees; the node warns once.
"""

from __future__ import annotations

import cv2
import numpy as np

from skyeye_core.geometry import resize_intrinsics

__all__ = ["prepare_input", "aspect_mismatch"]


def prepare_input(rgb: np.ndarray, K: np.ndarray, image_wh: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Resize ``rgb`` (H, W, 3) uint8 to ``image_wh`` (W, H) and rescale ``K`` (3, 3) to match.

    Returns:
        ``(rgb_model (H', W', 3) uint8 contiguous, K_model (3, 3) float64)``; no copy and the
        same K when the size already matches.
    """
    h, w = rgb.shape[:2]
    to_w, to_h = int(image_wh[0]), int(image_wh[1])
    K = np.asarray(K, dtype=np.float64)
    if (w, h) == (to_w, to_h):
        return np.ascontiguousarray(rgb), K
    shrinking = to_w < w and to_h < h
    resized = cv2.resize(rgb, (to_w, to_h), interpolation=cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR)
    return resized, resize_intrinsics(K, (w, h), (to_w, to_h))


def aspect_mismatch(from_wh: tuple[int, int], to_wh: tuple[int, int], tol: float = 0.01) -> bool:
    """True when the aspect ratios W/H differ by more than ``tol`` (relative)."""
    a = from_wh[0] / from_wh[1]
    b = to_wh[0] / to_wh[1]
    return abs(a / b - 1.0) > tol
