"""Reader of the extract directory (DESIGN.md section 4; contract in docs/interfaces.md).

Layout::

    DIR/manifest.json        schema version, sources, image size, K, T_base_cam, classes, grid, summary
    DIR/frames.jsonl         one line per frame: index, stamp_ns, scene, bag, T_odom_cam (16 floats,
                             row-major), labelled, has {rgb, fv_semantic, depth_gt, bev_gt}
    DIR/windows.json         windows per labelled frame (skyeye_core.data.windows)
    DIR/rgb/NNNNNN.png       RGB at manifest image_wh
    DIR/fv_semantic/NNNNNN.png   FV class ids, 255 = ignore
    DIR/depth_gt/NNNNNN.png  uint16 millimetres, 0 = none          (optional)
    DIR/bev_gt/NNNNNN.png    BEV class ids, picture view, 255 = unknown (optional)
    DIR/depth_pred/NNNNNN.npy    float16 metres (skyeye predict-depth)
    DIR/pseudolabels/NNNNNN.png  BEV class ids, picture view (skyeye pseudolabel)

``NNNNNN`` is the zero-padded frame index. Frames are in temporal order; ``scene`` ids are
increasing.

Reading a frame file that is missing (although ``frames.jsonl`` lists it), truncated or corrupt raises one
:class:`InputError` naming the file and what was expected (:mod:`.files`), so every command stops on it the same
way instead of skipping the frame.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry import GridSpec, picture_to_tensor
from .files import read_depth_npy, read_depth_png, read_label_png, read_rgb_png
from .windows import Window, implicit_windows, windows_from_json

__all__ = [
    "SCHEMA_VERSION",
    "KINDS",
    "FrameRecord",
    "Extract",
    "frame_filename",
    "frame_to_json",
    "frame_from_json",
]

SCHEMA_VERSION = 1
# kind -> (directory, suffix)
KINDS: dict[str, tuple[str, str]] = {
    "rgb": ("rgb", ".png"),
    "fv_semantic": ("fv_semantic", ".png"),
    "depth_gt": ("depth_gt", ".png"),
    "bev_gt": ("bev_gt", ".png"),
    "depth_pred": ("depth_pred", ".npy"),
    "pseudolabels": ("pseudolabels", ".png"),
}
_ALIASES = {"pseudolabel": "pseudolabels"}
_EXTRACTED = ("rgb", "fv_semantic", "depth_gt", "bev_gt")  # listed in frames.jsonl "has"; the others by file


def frame_filename(kind: str, index: int) -> str:
    """Relative path of a frame file, e.g. ``rgb/000042.png``."""
    d, suffix = KINDS[_ALIASES.get(kind, kind)]
    return f"{d}/{int(index):06d}{suffix}"


@dataclass(frozen=True)
class FrameRecord:
    """One line of ``frames.jsonl``.

    Attributes:
        index: frame index (file name stem).
        stamp_ns: image header stamp, integer nanoseconds.
        scene: scene id.
        T_odom_cam: (4, 4) camera pose in the odometry frame (odometry interpolated at the stamp).
        labelled: an FV label exists for this frame.
        has: which frame files the extract step wrote (rgb, fv_semantic, depth_gt, bev_gt).
        bag: index of the source bag in ``manifest["source"]["bags"]``.
    """

    index: int
    stamp_ns: int
    scene: int
    T_odom_cam: np.ndarray
    labelled: bool
    has: dict = field(default_factory=dict)
    bag: int = 0


def frame_to_json(f: FrameRecord, K: np.ndarray | None = None) -> dict:
    """JSON line of a frame (``K`` only when intrinsics change mid-bag and that was allowed)."""
    d = {
        "index": int(f.index),
        "stamp_ns": int(f.stamp_ns),
        "scene": int(f.scene),
        "bag": int(f.bag),
        "T_odom_cam": [float(v) for v in np.asarray(f.T_odom_cam, dtype=np.float64).reshape(16)],
        "labelled": bool(f.labelled),
        "has": {k: bool(v) for k, v in f.has.items()},
    }
    if K is not None:
        d["K"] = [float(v) for v in np.asarray(K).reshape(9)]
    return d


def frame_from_json(d: dict) -> FrameRecord:
    """Inverse of :func:`frame_to_json` (without K)."""
    return FrameRecord(
        index=int(d["index"]),
        stamp_ns=int(d["stamp_ns"]),
        scene=int(d["scene"]),
        T_odom_cam=np.asarray(d["T_odom_cam"], dtype=np.float64).reshape(4, 4),
        labelled=bool(d["labelled"]),
        has=dict(d.get("has", {})),
        bag=int(d.get("bag", 0)),
    )


class Extract:
    """Read-only view of an extract directory.

    Attributes:
        root: the directory.
        manifest: the parsed ``manifest.json``.
        K: (3, 3) intrinsics of the extracted image size.
        image_wh: (W, H) of ``rgb/`` images.
        grid: GridSpec of ``bev_gt/`` and ``pseudolabels/``.
        T_base_cam: (4, 4) camera extrinsics.
        frames: list of :class:`FrameRecord`, index order.
        windows: list of :class:`Window`, ``t0`` order.
        window_config: the WindowConfig they were built with.
    """

    def __init__(self, path: str | Path):
        self.root = Path(path)
        mpath = self.root / "manifest.json"
        if not mpath.is_file():
            hint = " (an unfinished extract? run skyeye extract again to resume)" if self.root.with_name(self.root.name + ".partial").exists() else ""
            raise InputError(f"{mpath}: not found; expected an extract directory written by skyeye extract{hint}")
        try:
            self.manifest = json.loads(mpath.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{mpath}: not valid JSON ({exc})") from None
        if "shard" in self.manifest:
            sh = self.manifest["shard"]
            raise InputError(f"{self.root}: is shard {sh.get('index')}/{sh.get('count')} of an extract; merge the shards with skyeye extract --merge first")
        ver = self.manifest.get("schema_version")
        if ver != SCHEMA_VERSION:
            raise InputError(f"{mpath}: schema_version {ver!r}, expected {SCHEMA_VERSION}")
        try:
            self.K = np.asarray(self.manifest["K"], dtype=np.float64).reshape(3, 3)
            self.image_wh = tuple(int(v) for v in self.manifest["image_wh"])
            self.grid = GridSpec.from_dict(self.manifest["grid"])
            self.T_base_cam = np.asarray(self.manifest["T_base_cam"], dtype=np.float64).reshape(4, 4)
        except (KeyError, ValueError, TypeError) as exc:
            raise InputError(f"{mpath}: missing or malformed field ({exc})") from None
        self._frame_K: dict[int, np.ndarray] = {}
        self.frames: list[FrameRecord] = []
        fpath = self.root / "frames.jsonl"
        try:
            for n, line in enumerate(fpath.read_text().splitlines()):
                if not line.strip():
                    continue
                d = json.loads(line)
                fr = frame_from_json(d)
                if fr.index != len(self.frames):
                    raise InputError(f"{fpath}:{n + 1}: frame index {fr.index}, expected {len(self.frames)}")
                if "K" in d:
                    self._frame_K[fr.index] = np.asarray(d["K"], dtype=np.float64).reshape(3, 3)
                self.frames.append(fr)
        except FileNotFoundError:
            raise InputError(f"{fpath}: not found") from None
        except (json.JSONDecodeError, KeyError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"{fpath}: malformed line ({exc})") from None
        wpath = self.root / "windows.json"
        try:
            self.windows, self.window_config = windows_from_json(wpath)
        except FileNotFoundError:
            raise InputError(f"{wpath}: not found") from None
        except (json.JSONDecodeError, KeyError, ValueError, TypeError) as exc:
            raise InputError(f"{wpath}: malformed ({exc})") from None

    # ---- frames ---------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.frames)

    def K_of(self, i: int) -> np.ndarray:
        """Intrinsics (3, 3) of frame ``i`` (differs from ``K`` only if intrinsics changed mid-bag)."""
        return self._frame_K.get(int(i), self.K)

    def implicit_windows(self) -> list[Window]:
        """Windows with a complete implicit-supervision part."""
        return implicit_windows(self.windows)

    def scene_frames(self, scene: int) -> list[int]:
        """Frame indices of one scene."""
        return [f.index for f in self.frames if f.scene == scene]

    def path(self, kind: str, i: int) -> Path:
        """Path of a frame file; ``kind`` in rgb, fv_semantic, depth_gt, bev_gt, depth_pred, pseudolabels."""
        k = _ALIASES.get(kind, kind)
        if k not in KINDS:
            raise ValueError(f"unknown extract file kind {kind!r}; expected one of {sorted(KINDS)}")
        return self.root / frame_filename(k, i)

    def listed(self, kind: str, i: int) -> bool:
        """Frame ``i`` has a file of ``kind``: ``frames.jsonl``'s ``has`` for the kinds skyeye extract writes (rgb,
        fv_semantic, depth_gt, bev_gt) when that kind's directory exists (a view of an extract without, e.g.,
        ``bev_gt/`` has none), the file itself for the later kinds (depth_pred, pseudolabels).

        A listed file that is missing is an error when it is read (:meth:`rgb`, :meth:`bev_gt`, ...), never a
        frame silently left out."""
        k = _ALIASES.get(kind, kind)
        if not 0 <= int(i) < len(self.frames):
            return False
        if k in _EXTRACTED:
            return bool(self.frames[int(i)].has.get(k, k == "rgb")) and (self.root / KINDS[k][0]).is_dir()
        return self.path(k, i).is_file()

    def _opt(self, kind: str, i: int) -> Path | None:
        """Path of an optional frame file, None when the frame has none; InputError when it is listed but missing."""
        p = self.path(kind, i)
        if p.is_file():
            return p
        if self.listed(kind, i):
            raise InputError(f"{p}: missing; {self.root / 'frames.jsonl'} lists a {kind} file for frame {int(i)}")
        return None

    def rgb(self, i: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB."""
        return read_rgb_png(self.path("rgb", i))

    def fv_semantic(self, i: int) -> np.ndarray | None:
        """(H, W) uint8 FV class ids (255 = ignore), or None for an unlabelled frame."""
        p = self._opt("fv_semantic", i)
        return read_label_png(p) if p else None

    def depth_gt(self, i: int) -> np.ndarray | None:
        """(H, W) float32 metres (0 = none), or None."""
        p = self._opt("depth_gt", i)
        return read_depth_png(p) if p else None

    def depth_pred(self, i: int) -> np.ndarray | None:
        """(H, W) float32 metres predicted by the depth net, or None."""
        p = self._opt("depth_pred", i)
        return read_depth_npy(p) if p else None

    def bev_gt(self, i: int) -> np.ndarray | None:
        """(Z, X) uint8 BEV ground truth in the tensor view (255 = unknown), or None."""
        p = self._opt("bev_gt", i)
        return picture_to_tensor(read_label_png(p)) if p else None

    def pseudolabel(self, i: int) -> np.ndarray | None:
        """(Z, X) uint8 BEV pseudolabel in the tensor view (255 = unknown), or None."""
        p = self._opt("pseudolabels", i)
        return picture_to_tensor(read_label_png(p)) if p else None

    def T_odom_cam(self) -> np.ndarray:
        """(N, 4, 4) camera poses of all frames."""
        return np.stack([f.T_odom_cam for f in self.frames]) if self.frames else np.zeros((0, 4, 4))
