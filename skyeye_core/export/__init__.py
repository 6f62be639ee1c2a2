"""ONNX export and the ONNX Runtime inference wrapper (the node uses :class:`OnnxBevModel`)."""

from .metadata import METADATA_KEY, SCHEMA_VERSION, ModelMetadata
from .runtime import BevResult, OnnxBevModel, choose_providers

__all__ = ["METADATA_KEY", "SCHEMA_VERSION", "ModelMetadata", "BevResult", "OnnxBevModel", "choose_providers"]
