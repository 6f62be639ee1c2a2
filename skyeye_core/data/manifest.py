"""The ``manifest.json`` of an extract directory: one builder for every writer (bags or arrays)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..classes import BEV_CLASSES, FV_CLASSES, IGNORE_ID
from ..geometry import GridSpec
from .extract import SCHEMA_VERSION, FrameRecord
from .windows import Window, implicit_windows

__all__ = ["build_manifest"]


def build_manifest(*, source: dict, image_wh: tuple[int, int], source_image_wh: tuple[int, int], K: np.ndarray,
                   per_frame_K: bool, T_base_cam: np.ndarray, grid_name: str, grid: GridSpec,
                   records: Sequence[FrameRecord], windows: Sequence[Window], summary: dict,
                   options: dict | None = None) -> dict:
    """Manifest dict (DESIGN.md section 4): sizes, K (3, 3), T_base_cam (4, 4), classes, GridSpec and the
    frame/window counts derived from ``records`` and ``windows``."""
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "kind": "skyeye_extract",
        "source": source,
        "image_wh": list(image_wh),
        "source_image_wh": list(source_image_wh),
        "K": np.asarray(K, np.float64).tolist(),
        "per_frame_K": bool(per_frame_K),
        "T_base_cam": np.asarray(T_base_cam, np.float64).tolist(),
        "classes": {"fv": list(FV_CLASSES), "bev": list(BEV_CLASSES), "ignore_id": IGNORE_ID},
        "grid_name": grid_name,
        "grid": grid.to_dict(),
    }
    if options is not None:
        manifest["options"] = options
    manifest.update({
        "num_frames": len(records),
        "num_labelled": sum(r.labelled for r in records),
        "num_scenes": len({r.scene for r in records}),
        "num_windows": len(windows),
        "num_implicit_windows": len(implicit_windows(windows)),
        "num_depth_gt": sum(r.has["depth_gt"] for r in records),
        "num_bev_gt": sum(r.has["bev_gt"] for r in records),
        "summary": summary,
    })
    return manifest
