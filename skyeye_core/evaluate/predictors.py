"""BEV predictors that evaluation can score: a checkpoint (torch), an exported ``.onnx``, or any test double.

A predictor has ``name``, ``grid`` (:class:`~skyeye_core.geometry.GridSpec` of its output), ``image_wh`` (the input
size it expects; None = any) and ``predict(image_rgb (H, W, 3) uint8, K (3, 3)) -> (Z, X) uint8`` BEV class ids in
the tensor view (255 = no prediction). :func:`prepare_frame` resizes an image of another size to ``image_wh`` and
scales the intrinsics with it (:func:`skyeye_core.geometry.resize_intrinsics`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError
from ..geometry import GridSpec, resize_intrinsics

if TYPE_CHECKING:
    from ..model.skyeye import SkyEyeNet

__all__ = ["BevPredictor", "TorchBevPredictor", "OnnxBevPredictor", "load_predictor", "prepare_frame"]


@runtime_checkable
class BevPredictor(Protocol):
    name: str
    grid: GridSpec
    image_wh: tuple[int, int] | None

    def predict(self, image_rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 RGB + (3, 3) K -> (Z, X) uint8 BEV ids (tensor view)."""
        ...


def prepare_frame(image_rgb: np.ndarray, K: np.ndarray, image_wh: tuple[int, int] | None) -> tuple[np.ndarray, np.ndarray]:
    """Resize ``image_rgb`` to ``image_wh`` (W, H) with its intrinsics; unchanged when sizes agree or ``image_wh`` is None."""
    h, w = image_rgb.shape[:2]
    if image_wh is None or (w, h) == tuple(image_wh):
        return image_rgb, np.asarray(K, dtype=np.float64)
    import cv2

    tw, th = int(image_wh[0]), int(image_wh[1])
    interp = cv2.INTER_AREA if tw < w else cv2.INTER_LINEAR
    return cv2.resize(image_rgb, (tw, th), interpolation=interp), resize_intrinsics(K, (w, h), (tw, th))


class TorchBevPredictor:
    """A :class:`~skyeye_core.model.SkyEyeNet` (eval mode, no grad): argmax of ``bev_logits``.

    Args:
        net: the network (its ``cfg`` gives grid and image size).
        name: label for tables.
        device: torch device string.
    """

    def __init__(self, net: SkyEyeNet, name: str = "model", device: str = "cpu") -> None:
        import torch

        self._torch = torch
        self.net = net.to(device).eval()
        self.device = device
        self.name = name
        self.grid = net.cfg.grid
        self.image_wh = tuple(net.cfg.image_wh)
        self.profile = net.cfg.name

    def predict(self, image_rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        torch = self._torch
        img, K = prepare_frame(image_rgb, K, self.image_wh)
        x = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1)[None].to(self.device, torch.float32) / 255.0
        k = torch.as_tensor(K, dtype=torch.float32, device=self.device)[None]
        with torch.no_grad():  # (inference_mode measured 3x slower on CPU here: other conv kernels)
            out = self.net(x, k, heads=("bev",))
        return out.bev_logits[0].argmax(dim=0).to(torch.uint8).cpu().numpy()


class OnnxBevPredictor:
    """An exported model through :class:`~skyeye_core.export.runtime.OnnxBevModel` (the node's runtime)."""

    def __init__(self, path: str | os.PathLike, num_threads: int = 0, name: str | None = None) -> None:
        from ..export.runtime import OnnxBevModel

        self.model = OnnxBevModel(path, num_threads=num_threads)
        self.name = name or Path(path).stem
        self.grid = self.model.metadata.grid
        self.image_wh = tuple(self.model.metadata.image_wh)
        self.profile = self.model.metadata.profile

    def predict(self, image_rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        img, K = prepare_frame(image_rgb, K, self.image_wh)
        return self.model.run(np.ascontiguousarray(img), K).classes


def _load_net(path: Path):
    """The network of a checkpoint: the project's one format (:func:`skyeye_core.model.checkpoint.load_checkpoint`)."""
    from ..model.checkpoint import load_checkpoint

    net, _ = load_checkpoint(path)
    return net


def load_predictor(model: str | os.PathLike | SkyEyeNet | BevPredictor | Any, num_threads: int = 0, name: str | None = None) -> BevPredictor:
    """A predictor from a path (``.onnx`` or a checkpoint), a SkyEyeNet, or an object that already is one.

    Raises:
        InputError: the file is missing or is neither an ONNX export nor a SkyEye checkpoint.
    """
    if isinstance(model, BevPredictor) and not isinstance(model, (str, os.PathLike)):
        return model
    if isinstance(model, (str, os.PathLike)):
        path = Path(model)
        if not path.is_file():
            raise InputError(f"model {path}: file not found; expected a checkpoint (.pt) or an exported .onnx")
        if path.suffix.lower() == ".onnx":
            return OnnxBevPredictor(path, num_threads=num_threads, name=name)
        import torch

        from ..train.runtime import pick_threads

        # 0 = every core only on an idle machine, else 1 (2 threads next to other processes measured 0.6-1.2 s
        # per lite frame against 0.23-0.39 s with 1)
        torch.set_num_threads(pick_threads(num_threads))
        return TorchBevPredictor(_load_net(path), name=name or _run_name(path))
    if hasattr(model, "cfg") and hasattr(model, "bev_logits"):
        return TorchBevPredictor(model, name=name or "model")
    raise InputError(f"model: expected a checkpoint or .onnx path, got {type(model).__name__}")


def _run_name(path: Path) -> str:
    """``RUN/last.pt`` -> ``RUN``; any other file -> its stem."""
    return path.parent.name if path.stem in ("last", "best") or path.stem.startswith("step_") else path.stem
