"""File formats of the extract directory (DESIGN.md section 4), each written atomically.

Every writer encodes in memory, writes a temporary sibling and renames it into place, so a
file that exists is complete (a crash or a full disk leaves at most a ``*.tmp`` behind).

* RGB: 8-bit PNG, RGB order on disk as PNG stores it (cv2 is handed BGR).
* FV labels, BEV maps: 8-bit single-channel PNG of class ids, 255 = ignore/unknown; BEV maps in
  the picture view (forward up, left on the left).
* depth GT: 16-bit PNG, millimetres, 0 = no depth (values beyond 65.535 m are stored as 0).
* depth predictions: ``.npy`` float16 metres.
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np

from ..atomic import atomic_write_bytes, atomic_write_json
from ..errors import InputError

__all__ = [
    "atomic_write_bytes",
    "atomic_write_json",
    "write_rgb_png",
    "read_rgb_png",
    "write_label_png",
    "read_label_png",
    "depth_m_to_mm16",
    "write_depth_png",
    "read_depth_png",
    "write_depth_npy",
    "read_depth_npy",
    "DEPTH_PNG_MAX_M",
]

DEPTH_PNG_MAX_M = 65.535


# zlib strategy / PNG row filter per content (measured on 704x192 frames, see docs/extract_depth.md):
# photos: SUB filter + Huffman-only coding (2x faster than the default, 10 % smaller);
# class-id maps: no filter + run-length coding (5x faster); depth: run-length coding.
_PNG_PARAMS = {
    "rgb": (cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv2.IMWRITE_PNG_FILTER_SUB),
    "labels": (cv2.IMWRITE_PNG_STRATEGY_RLE, cv2.IMWRITE_PNG_FILTER_NONE),
    "depth": (cv2.IMWRITE_PNG_STRATEGY_RLE, None),
}


def _encode_png(arr: np.ndarray, level: int, content: str) -> bytes:
    strategy, filt = _PNG_PARAMS[content]
    params = [cv2.IMWRITE_PNG_COMPRESSION, int(level), cv2.IMWRITE_PNG_STRATEGY, strategy]
    if filt is not None:
        params += [cv2.IMWRITE_PNG_FILTER, filt]
    ok, buf = cv2.imencode(".png", arr, params)
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the IEND chunk every complete PNG ends with


def _read(path: Path, flags: int, what: str) -> np.ndarray:
    """Decoded PNG; InputError naming the file and ``what`` was expected when it is missing, truncated or corrupt."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except FileNotFoundError:
        raise InputError(f"{path}: missing; expected {what}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror or exc}); expected {what}") from None
    if data[:8].tobytes() != _PNG_SIGNATURE:
        raise InputError(f"{path}: not a PNG ({data.size} bytes, no PNG signature); expected {what}")
    if data[-12:].tobytes() != _PNG_END:  # checked first: OpenCV would log its own lines about a cut-off buffer
        raise InputError(f"{path}: truncated PNG ({data.size} bytes, no IEND chunk at the end); expected {what}")
    img = cv2.imdecode(data, flags)
    if img is None:
        raise InputError(f"{path}: corrupt PNG ({data.size} bytes, cannot be decoded); expected {what}")
    return img


def write_rgb_png(path: Path, rgb: np.ndarray, level: int = 1) -> None:
    """RGB (H, W, 3) uint8 -> PNG."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"{path}: expected (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")
    atomic_write_bytes(path, _encode_png(np.ascontiguousarray(rgb[:, :, ::-1]), level, "rgb"))


def read_rgb_png(path: Path) -> np.ndarray:
    """PNG -> RGB (H, W, 3) uint8; InputError naming the file when it is missing or unreadable."""
    return np.ascontiguousarray(_read(path, cv2.IMREAD_COLOR, "an RGB PNG")[:, :, ::-1])


def write_label_png(path: Path, labels: np.ndarray, level: int = 1) -> None:
    """Class ids (H, W) uint8 -> 8-bit grey PNG."""
    if labels.ndim != 2 or labels.dtype != np.uint8:
        raise ValueError(f"{path}: expected (H, W) uint8 ids, got {labels.shape} {labels.dtype}")
    atomic_write_bytes(path, _encode_png(np.ascontiguousarray(labels), level, "labels"))


def read_label_png(path: Path) -> np.ndarray:
    """8-bit PNG -> (H, W) uint8; InputError naming the file when it is missing, unreadable or not one 8-bit channel."""
    img = _read(path, cv2.IMREAD_UNCHANGED, "a single-channel 8-bit PNG of class ids")
    if img.ndim != 2 or img.dtype != np.uint8:
        raise InputError(f"{path}: expected a single-channel 8-bit PNG, got {img.shape} {img.dtype}")
    return img


def depth_m_to_mm16(depth_m: np.ndarray) -> np.ndarray:
    """Metres (H, W) float -> uint16 millimetres; NaN/Inf, <= 0 and > 65.535 m become 0 (none)."""
    mm = np.rint(np.asarray(depth_m, dtype=np.float64) * 1000.0)
    with np.errstate(invalid="ignore"):
        ok = (mm > 0) & (mm <= 65535)  # False for NaN; Inf fails the upper bound
    mm[~ok] = 0
    return mm.astype(np.uint16)


def write_depth_png(path: Path, depth_m: np.ndarray, level: int = 1) -> None:
    """Depth (H, W) metres -> 16-bit PNG of millimetres (0 = none)."""
    if np.asarray(depth_m).ndim != 2:
        raise ValueError(f"{path}: expected (H, W) depth, got {np.asarray(depth_m).shape}")
    atomic_write_bytes(path, _encode_png(depth_m_to_mm16(depth_m), level, "depth"))


def read_depth_png(path: Path) -> np.ndarray:
    """16-bit PNG of millimetres -> (H, W) float32 metres (0 = none); InputError when missing or unreadable."""
    img = _read(path, cv2.IMREAD_UNCHANGED, "a single-channel 16-bit PNG of depth in millimetres")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise InputError(f"{path}: expected a single-channel 16-bit PNG, got {img.shape} {img.dtype}")
    return img.astype(np.float32) / 1000.0


def write_depth_npy(path: Path, depth_m: np.ndarray) -> None:
    """Depth (H, W) metres -> ``.npy`` float16."""
    buf = io.BytesIO()
    np.save(buf, np.asarray(depth_m, dtype=np.float16), allow_pickle=False)
    atomic_write_bytes(path, buf.getvalue())


def read_depth_npy(path: Path) -> np.ndarray:
    """``.npy`` depth -> (H, W) float32 metres; InputError naming the file when missing, truncated or not 2-D."""
    what = "an (H, W) float .npy of depth in metres (skyeye predict-depth)"
    try:
        arr = np.load(str(path), allow_pickle=False)
    except FileNotFoundError:
        raise InputError(f"{path}: missing; expected {what}") from None
    except (ValueError, EOFError, OSError) as exc:  # numpy reports a cut-off file as ValueError("EOF: ...")
        raise InputError(f"{path}: truncated or corrupt .npy ({str(exc).splitlines()[0]}); expected {what}") from None
    if arr.ndim != 2 or arr.dtype.kind != "f":
        raise InputError(f"{path}: {arr.shape} {arr.dtype} array; expected {what}")
    return arr.astype(np.float32)
