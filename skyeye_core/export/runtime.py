"""ONNX Runtime inference wrapper: what the node and replay run (numpy in, numpy out).

The ONNX contract (DESIGN.md section 4): inputs ``image`` uint8 ``(1, H, W, 3)`` RGB and
``intrinsics`` float32 ``(1, 3, 3)`` in pixels of that image; outputs ``bev_classes``
uint8 ``(1, Z, X)``, ``bev_confidence`` float32 ``(1, Z, X)`` and optionally ``bev_logits``
float32 ``(1, C, Z, X)``. BEV outputs are in the tensor view (z = 0 nearest the camera,
x = 0 at the left edge). ``metadata_props['skyeye']`` holds :class:`ModelMetadata` JSON.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .metadata import METADATA_KEY, ModelMetadata

__all__ = ["BevResult", "OnnxBevModel", "choose_providers"]


@dataclass(frozen=True)
class BevResult:
    """One frame's BEV output, tensor view.

    Attributes:
        classes: uint8 (Z, X) class ids.
        confidence: float32 (Z, X) softmax probability of the chosen class.
        logits: float32 (C, Z, X) or None when the graph has no ``bev_logits`` output.
    """

    classes: np.ndarray
    confidence: np.ndarray
    logits: np.ndarray | None = None


def choose_providers(prefer_gpu: bool = True) -> list[str]:
    """CUDA first when this onnxruntime build offers it, else CPU."""
    import onnxruntime as ort

    available = ort.get_available_providers()
    if prefer_gpu and "CUDAExecutionProvider" in available:
        return ["CUDAExecutionProvider", "CPUExecutionProvider"]
    return ["CPUExecutionProvider"]


class OnnxBevModel:
    """A loaded SkyEye ONNX model.

    Args:
        path: the ``.onnx`` file.
        num_threads: intra-op threads (0 = onnxruntime's default).
        prefer_gpu: use CUDA when available.
        spin: let idle intra-op threads busy-wait (onnxruntime's default). Off here: on a shared
            CPU (a robot computer running a whole stack) spinning threads steal cycles from other
            nodes and measured slower under load (benchmarks/results/model.md).
    Raises:
        InputError: the file is missing, not ONNX, or not a SkyEye export.
    """

    def __init__(self, path: str | os.PathLike, num_threads: int = 0, prefer_gpu: bool = True,
                 spin: bool = False) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"model {self.path}: file not found")
        opts = ort.SessionOptions()
        if num_threads > 0:
            opts.intra_op_num_threads = int(num_threads)
            opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
        try:
            self.session = ort.InferenceSession(str(self.path), sess_options=opts, providers=choose_providers(prefer_gpu))
        except Exception as exc:  # onnxruntime raises its own exception types
            raise InputError(f"model {self.path}: not a loadable ONNX file ({str(exc).splitlines()[0]})") from None
        meta = self.session.get_modelmeta().custom_metadata_map
        if METADATA_KEY not in meta:
            raise InputError(f"model {self.path}: not a SkyEye export (metadata_props has no '{METADATA_KEY}' entry)")
        try:
            self.metadata = ModelMetadata.from_json(meta[METADATA_KEY])
        except ValueError as exc:
            raise InputError(f"model {self.path}: {exc}") from None
        inputs = {i.name for i in self.session.get_inputs()}
        if inputs != {"image", "intrinsics"}:
            raise InputError(f"model {self.path}: inputs {sorted(inputs)}, expected ['image', 'intrinsics']")
        self.output_names = [o.name for o in self.session.get_outputs()]
        for name in ("bev_classes", "bev_confidence"):
            if name not in self.output_names:
                raise InputError(f"model {self.path}: output '{name}' missing (outputs: {self.output_names})")
        self.providers = self.session.get_providers()

    @property
    def provider(self) -> str:
        """The execution provider actually used first (e.g. ``CPUExecutionProvider``)."""
        return self.providers[0]

    def run(self, image_rgb: np.ndarray, K: np.ndarray) -> BevResult:
        """Run one frame.

        Args:
            image_rgb: uint8 (H, W, 3) RGB, any size the graph accepts (usually
                ``metadata.image_wh``; resizing is the caller's job).
            K: (3, 3) intrinsics in pixels of ``image_rgb``.
        Returns:
            :class:`BevResult` in the tensor view, shape ``metadata.grid.bev_shape_zx``.
        """
        if image_rgb.dtype != np.uint8 or image_rgb.ndim != 3 or image_rgb.shape[2] != 3:
            raise InputError(f"image: expected uint8 (H, W, 3) RGB, got {image_rgb.dtype} {image_rgb.shape}")
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"intrinsics: expected a finite 3x3 K with fx, fy > 0, got {K.tolist()}")
        if abs(K[0, 1]) > 1e-6 * K[0, 0]:
            raise InputError(f"intrinsics: skew K[0,1] = {K[0, 1]} is not supported (the model assumes zero skew)")
        feeds = {
            "image": np.ascontiguousarray(image_rgb[None]),
            "intrinsics": np.asarray(K, dtype=np.float32).reshape(1, 3, 3),
        }
        outs = dict(zip(self.output_names, self.session.run(self.output_names, feeds)))
        logits = outs.get("bev_logits")
        return BevResult(
            classes=outs["bev_classes"][0].astype(np.uint8, copy=False),
            confidence=outs["bev_confidence"][0].astype(np.float32, copy=False),
            logits=None if logits is None else logits[0],
        )
