"""Write an extract directly from arrays (tests, the synthetic world, converters of other datasets).

``write_extract(out, K, T_base_cam, frames)`` produces the same layout as ``skyeye extract``
(staged, then renamed), without a bag.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import PAPER_GRID, GridSpec
from .extract import FrameRecord
from .manifest import build_manifest
from .windows import WindowConfig, build_windows
from .writer import ExtractWriter

__all__ = ["ArrayFrame", "write_extract"]


@dataclass
class ArrayFrame:
    """One frame given as arrays.

    Attributes:
        stamp_ns: stamp; T_odom_cam: (4, 4) camera pose; rgb: (H, W, 3) uint8;
        fv_labels: (H, W) uint8 or None; depth_m: (H, W) float metres or None;
        bev_gt: (Z, X) uint8 tensor view or None; scene: scene id (non-decreasing).
    """

    stamp_ns: int
    T_odom_cam: np.ndarray
    rgb: np.ndarray
    fv_labels: np.ndarray | None = None
    depth_m: np.ndarray | None = None
    bev_gt: np.ndarray | None = None
    scene: int = 0


def write_extract(out: str | Path, K: np.ndarray, T_base_cam: np.ndarray, frames: Iterable[ArrayFrame],
                  grid: GridSpec = PAPER_GRID, windows: WindowConfig | None = None, overwrite: bool = False,
                  source: str = "arrays") -> Path:
    """Write ``frames`` (temporal order) as an extract at ``out``; returns ``out``.

    ``windows`` defaults to ``WindowConfig()``.
    """
    windows = WindowConfig() if windows is None else windows
    out = Path(out)
    writer = ExtractWriter(out, {"source": source, "nonce": str(out)}, overwrite=overwrite)
    records: list[FrameRecord] = []
    wh = None
    for i, f in enumerate(frames):
        if wh is None:
            wh = (int(f.rgb.shape[1]), int(f.rgb.shape[0]))
        writer.write_rgb(i, f.rgb)
        if f.fv_labels is not None:
            writer.write_fv_semantic(i, f.fv_labels)
        if f.depth_m is not None:
            writer.write_depth_gt(i, f.depth_m)
        if f.bev_gt is not None:
            writer.write_bev_gt(i, f.bev_gt)
        records.append(FrameRecord(i, int(f.stamp_ns), int(f.scene), np.asarray(f.T_odom_cam, np.float64),
                                   f.fv_labels is not None,
                                   {"rgb": True, "fv_semantic": f.fv_labels is not None, "depth_gt": f.depth_m is not None,
                                    "bev_gt": f.bev_gt is not None}))
    if not records:
        raise ValueError("write_extract: no frames")
    ws = build_windows(np.array([r.scene for r in records]), np.array([r.labelled for r in records]), windows)
    manifest = build_manifest(
        source={"bags": [], "arrays": source}, image_wh=wh, source_image_wh=wh, K=K, per_frame_K=False,
        T_base_cam=T_base_cam, grid_name="paper" if grid == PAPER_GRID else "custom", grid=grid,
        records=records, windows=ws, summary={"counts": [], "notes": []},
    )
    return writer.finish(manifest, records, ws, windows)



