"""Table 3 ablation "IPM instead of depth": a depth map from intersecting every pixel ray with flat ground.

The ground is the plane ``z_base = 0`` of the vehicle frame (base_link on the ground, REP-105 style), carried into
the camera by ``T_base_cam``; ``camera_height_m`` overrides the camera's height above that plane. Pixels whose ray
does not hit the ground in front of the camera (at and above the horizon) get depth 0 ("no depth"). Everything
downstream is unchanged, so vertical structures (buildings, cars) smear along their rays as in the paper.
"""

from __future__ import annotations

import numpy as np

from .lift import pixel_rays

__all__ = ["ipm_depth_map"]


def ipm_depth_map(
    K: np.ndarray,
    image_wh: tuple[int, int],
    T_base_cam: np.ndarray,
    camera_height_m: float | None = None,
    max_depth_m: float | None = None,
) -> np.ndarray:
    """Flat-ground z-depth of every pixel.

    Args:
        K: (3, 3) intrinsics of the image.
        image_wh: (W, H) pixels.
        T_base_cam: (4, 4) camera optical frame -> vehicle base frame (z up).
        camera_height_m: height of the camera above the ground; ``None`` = ``T_base_cam[2, 3]``.
        max_depth_m: depths beyond this become 0 (None = keep all).
    Returns:
        (H, W) float32 z-depth in metres, 0 where the ray misses the ground.
    """
    w, h = int(image_wh[0]), int(image_wh[1])
    T = np.asarray(T_base_cam, dtype=np.float64)
    height = float(T[2, 3]) if camera_height_m is None else float(camera_height_m)
    if not height > 0:
        raise ValueError(f"ipm_depth_map: camera height must be > 0 m above the ground, got {height}")
    rays = pixel_rays(K, (h, w)).astype(np.float64)  # (H, W, 3), z = 1
    # base z of a point d * ray: R[2] . (d ray) + t_z, with t_z := height. Ground where it is 0.
    down = rays @ T[2, :3]  # (H, W): base-z change per metre of camera z
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(down < -1e-9, -height / down, 0.0)
    if max_depth_m is not None:
        d[d > max_depth_m] = 0.0
    return d.astype(np.float32)
