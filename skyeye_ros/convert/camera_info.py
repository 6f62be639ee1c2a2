"""``sensor_msgs/CameraInfo`` -> intrinsics of the published image (P or K; binning and ROI)."""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError

__all__ = ["camera_info_to_K", "check_image_size", "camera_info_for_image"]


def camera_info_to_K(msg, rectified: bool = True) -> tuple[np.ndarray, tuple[int, int]]:
    """Intrinsics of the image a ``sensor_msgs/CameraInfo`` describes.

    Args:
        msg: the CameraInfo.
        rectified: True for a rectified image (uses ``P[:3, :3]``), False for the raw image
            (uses ``K``; distortion ``D`` is not applied here).
    Returns:
        ``(K (3, 3) float64, (W, H))`` of the image as published: ROI crop and binning applied
        like image_geometry (``fx /= bx``, ``cx = (cx - roi.x_offset) / bx``, same for y;
        binning 0 means 1; an ROI of zero width or height means the full frame).
    Raises:
        InputError: ``K[0] == 0`` (uncalibrated), ``P[0] == 0`` for rectified, a bad size.
    """
    k = np.asarray(msg.k, dtype=np.float64).reshape(-1)
    if k.size != 9:
        raise InputError(f"CameraInfo.k has {k.size} values; expected 9")
    if k[0] == 0:
        raise InputError("CameraInfo.k[0] (fx) is 0: the camera is uncalibrated; expected a calibrated CameraInfo")
    if rectified:
        p = np.asarray(msg.p, dtype=np.float64).reshape(-1)
        if p.size != 12:
            raise InputError(f"CameraInfo.p has {p.size} values; expected 12")
        if p[0] == 0:
            raise InputError(
                "CameraInfo.p[0] (fx') is 0: no rectified projection; expected P, or use rectified=False for K"
            )
        K = p.reshape(3, 4)[:, :3].copy()
    else:
        K = k.reshape(3, 3).copy()
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        which = "p" if rectified else "k"
        raise InputError(f"CameraInfo.{which}: fx, fy must be finite and > 0, got {K[0, 0]}, {K[1, 1]}")
    W, H = int(msg.width), int(msg.height)
    if W <= 0 or H <= 0:
        raise InputError(f"CameraInfo.width/height is {W}x{H}; expected a positive image size")
    bx = int(msg.binning_x) or 1
    by = int(msg.binning_y) or 1
    roi = msg.roi
    if int(roi.width) > 0 and int(roi.height) > 0:
        x0, y0, W, H = int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height)
        K[0, 2] -= x0
        K[1, 2] -= y0
    K[0, :] /= bx
    K[1, :] /= by
    return K, (W // bx, H // by)


def check_image_size(info_wh: tuple[int, int], image_wh: tuple[int, int], what: str = "CameraInfo") -> None:
    """Raise InputError when an image of ``image_wh`` (W, H) disagrees with its CameraInfo size."""
    if tuple(int(v) for v in info_wh) != tuple(int(v) for v in image_wh):
        raise InputError(
            f"{what}.width/height (after binning/ROI) is {info_wh[0]}x{info_wh[1]} but the image is "
            f"{image_wh[0]}x{image_wh[1]}; expected the same size"
        )


def camera_info_for_image(msg, image_wh: tuple[int, int], rectified: bool = True) -> np.ndarray:
    """:func:`camera_info_to_K` plus a check that the image size ``image_wh`` (W, H) agrees; returns K (3, 3)."""
    K, wh = camera_info_to_K(msg, rectified=rectified)
    check_image_size(wh, image_wh)
    return K
