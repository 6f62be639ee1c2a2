"""The metadata JSON stored in every exported ``.onnx`` file (DESIGN.md section 4).

The node and replay read it so that the ``.onnx`` file alone configures them. Stored as
``metadata_props`` key :data:`METADATA_KEY`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields

from ..classes import BEV_CLASSES, BEV_PALETTE
from ..config import config_from_dict
from ..geometry.grid import GridSpec

__all__ = ["METADATA_KEY", "SCHEMA_VERSION", "ModelMetadata"]

METADATA_KEY = "skyeye"
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class ModelMetadata:
    """What a SkyEye ONNX file says about itself.

    Attributes:
        grid: the GridSpec of the BEV output (``bev_classes`` is ``(1, *grid.bev_shape_zx)``).
        class_names: BEV class names, index = class id.
        palette: RGB colour per class id.
        image_wh: training image size (W, H); the node resizes input to it.
        profile: model profile name (``paper``, ``lite``, ...).
        camera_height_m: camera height above ground assumed by the grid (for the grid origin).
        outputs: output names present in the graph.
        quantization: None for an fp32 model; for an int8 model (DESIGN.md section 8) a mapping with at least
            ``scheme``, ``calibration_extract`` and ``frames`` (:mod:`skyeye_core.export.quantize`). Written to the
            JSON only when set, so fp32 files are unchanged.
    """

    grid: GridSpec
    class_names: tuple[str, ...] = BEV_CLASSES
    palette: tuple[tuple[int, int, int], ...] = tuple(tuple(int(v) for v in c) for c in BEV_PALETTE)
    image_wh: tuple[int, int] = (704, 192)
    profile: str = "lite"
    camera_height_m: float = 1.55
    outputs: tuple[str, ...] = ("bev_classes", "bev_confidence")
    schema_version: int = SCHEMA_VERSION
    extra: dict = field(default_factory=dict)
    quantization: dict | None = None

    def to_json(self) -> str:
        d = {
            "schema_version": self.schema_version,
            "grid": self.grid.to_dict(),
            "class_names": list(self.class_names),
            "palette": [list(c) for c in self.palette],
            "image_wh": list(self.image_wh),
            "profile": self.profile,
            "camera_height_m": self.camera_height_m,
            "outputs": list(self.outputs),
            "extra": self.extra,
        }
        if self.quantization is not None:
            d["quantization"] = self.quantization
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ModelMetadata:
        """Parse; raises ValueError naming the missing/invalid field."""
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"model metadata '{METADATA_KEY}' is not JSON: {exc}") from None
        if not isinstance(d, dict):
            raise ValueError(f"model metadata '{METADATA_KEY}': expected a JSON object")
        version = d.get("schema_version")
        if version != SCHEMA_VERSION:
            raise ValueError(f"model metadata schema_version {version!r} unsupported; expected {SCHEMA_VERSION}")
        optional = ("extra", "quantization")
        missing = [f.name for f in fields(cls) if f.name not in optional and f.name not in d]
        if missing:
            raise ValueError(f"model metadata '{METADATA_KEY}': missing field {missing[0]!r}")
        q = d.get("quantization")
        if q is not None and not (isinstance(q, dict) and {"scheme", "calibration_extract", "frames"} <= set(q)):
            raise ValueError(f"model metadata '{METADATA_KEY}': 'quantization' must be a mapping with scheme, "
                             f"calibration_extract and frames, got {q!r}")
        return config_from_dict(cls, d, f"model metadata '{METADATA_KEY}'")  # unknown keys, types: errors
