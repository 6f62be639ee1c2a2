"""ONNX export and the ONNX Runtime inference wrapper (the node uses :class:`OnnxBevModel`).

``export_onnx`` / ``export`` (torch) are imported lazily so that the node, which needs only
onnxruntime, never imports torch through this package.
"""

from .metadata import METADATA_KEY, SCHEMA_VERSION, ModelMetadata
from .runtime import BevResult, OnnxBevModel, choose_providers

__all__ = [
    "METADATA_KEY", "SCHEMA_VERSION", "ModelMetadata", "BevResult", "OnnxBevModel", "choose_providers",
    "export_onnx", "export",
]


def __getattr__(name: str):
    if name in ("export_onnx", "export"):
        from . import onnx_export

        return getattr(onnx_export, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
