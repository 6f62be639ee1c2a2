"""Training augmentation applied consistently to everything a sample carries (skyeye-reference.md 5).

A sample is a dict of numpy arrays; :func:`flip_sample` mirrors it left-right:

* ``image (H, W, 3)`` and every FV label map ``fv (S, H, W)``: columns reversed;
* ``K (3, 3)``: ``cx -> W - 1 - cx`` (pixel centre 0 at 0.0, so the mirror of pixel u is W - 1 - u;
  the reference's ``W - cx`` is the same mirror in its corner convention);
* poses ``T_cami_cam0 (S, 4, 4)``: conjugated by ``F = diag(-1, 1, 1, 1)`` (the mirrored world
  moves mirrored: lateral translation and yaw/roll change sign, reference 3.2);
* BEV maps ``bev (Z, X)`` (tensor view): columns reversed, i.e. lateral x -> -x. This needs a
  grid symmetric about the camera (``x_min = -x_max``), which the paper and lite grids are.

A camera point (x, y, z) seen at pixel u is seen at W - 1 - u in the flipped image with the
flipped K, exactly where the point (-x, y, z) projects; it lifts into the mirrored BEV cell.

:func:`colour_jitter` scales brightness, contrast and saturation with one draw per sample
(random order as in the reference), on the image only.
"""

from __future__ import annotations

import numpy as np

from ..geometry import GridSpec

__all__ = ["FLIP_X", "flip_sample", "colour_jitter", "check_flippable"]

FLIP_X = np.diag([-1.0, 1.0, 1.0, 1.0])


def check_flippable(grid: GridSpec) -> None:
    """ValueError when the BEV grid is not symmetric about the camera (a flip would move cells)."""
    if abs(grid.x_min_m + grid.x_max_m) > 1e-6 * max(1.0, grid.x_max_m):
        raise ValueError(f"flip augmentation needs a grid symmetric in x, got [{grid.x_min_m}, {grid.x_max_m}) m")


def flip_sample(sample: dict) -> dict:
    """Mirrored copy of ``sample`` (keys ``image``, ``K`` and optional ``fv``, ``T_cami_cam0``, ``bev``)."""
    out = dict(sample)
    w = sample["image"].shape[1]
    out["image"] = np.ascontiguousarray(sample["image"][:, ::-1])
    K = np.array(sample["K"], dtype=np.float64, copy=True)
    K[0, 2] = (w - 1) - K[0, 2]
    K[0, 1] = -K[0, 1]
    out["K"] = K
    if sample.get("fv") is not None:
        out["fv"] = np.ascontiguousarray(sample["fv"][..., ::-1])
    if sample.get("T_cami_cam0") is not None:
        out["T_cami_cam0"] = FLIP_X @ np.asarray(sample["T_cami_cam0"], dtype=np.float64) @ FLIP_X
    if sample.get("bev") is not None:
        out["bev"] = np.ascontiguousarray(sample["bev"][..., ::-1])
    return out


def colour_jitter(image: np.ndarray, rng: np.random.Generator, brightness: float = 0.2, contrast: float = 0.2,
                  saturation: float = 0.2) -> np.ndarray:
    """``image (H, W, 3)`` uint8 -> jittered uint8: each factor ~ U(1 - a, 1 + a), applied in random order."""
    x = image.astype(np.float32)
    ops = []
    if brightness > 0:
        ops.append(("b", rng.uniform(1 - brightness, 1 + brightness)))
    if contrast > 0:
        ops.append(("c", rng.uniform(1 - contrast, 1 + contrast)))
    if saturation > 0:
        ops.append(("s", rng.uniform(1 - saturation, 1 + saturation)))
    for j in rng.permutation(len(ops)):
        kind, f = ops[j]
        if kind == "b":
            x = x * f
        elif kind == "c":
            grey_mean = float((x @ np.array([0.299, 0.587, 0.114], np.float32)).mean())
            x = (x - grey_mean) * f + grey_mean
        else:
            grey = (x @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
            x = (x - grey) * f + grey
        x = np.clip(x, 0.0, 255.0)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)
