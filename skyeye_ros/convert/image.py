"""``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` <-> numpy."""

from __future__ import annotations

import sys

import numpy as np

from skyeye_core.errors import InputError

from ._fields import _assign_bytes, _bytes_view

__all__ = [
    "IMAGE_ENCODINGS",
    "image_to_numpy",
    "image_to_rgb",
    "numpy_to_image_fields",
    "fill_image_msg",
    "compressed_to_numpy",
    "encode_compressed",
]

# encoding -> (numpy dtype of one channel, channels)
IMAGE_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "rgba8": (np.dtype(np.uint8), 4),
    "bgra8": (np.dtype(np.uint8), 4),
    "mono8": (np.dtype(np.uint8), 1),
    "mono16": (np.dtype(np.uint16), 1),
    "16UC1": (np.dtype(np.uint16), 1),
    "32FC1": (np.dtype(np.float32), 1),
}
_COLOUR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
_NATIVE_BIG = sys.byteorder == "big"


def _unsupported(encoding: str, where: str = "Image.encoding") -> InputError:
    return InputError(f"{where} {encoding!r} is not supported; expected one of {', '.join(IMAGE_ENCODINGS)}")


# ---- sensor_msgs/Image --------------------------------------------------------------------


def image_to_numpy(msg) -> np.ndarray:
    """Pixels of a ``sensor_msgs/Image`` in native layout.

    Returns ``(H, W, C)`` uint8 for rgb8/bgr8 (C = 3) and rgba8/bgra8 (C = 4), ``(H, W)`` uint8 for
    mono8, ``(H, W)`` uint16 for mono16/16UC1 and ``(H, W)`` float32 for 32FC1, always in native byte
    order. Row padding (``step`` > width * bytes per pixel) is dropped. The result may be a
    read-only view of the message buffer: copy it before writing into it.

    Raises:
        InputError: unsupported encoding (bayer, yuv, ...), zero size, ``step`` too small or
            ``data`` shorter than ``step * height``.
    """
    enc = str(msg.encoding)
    if enc not in IMAGE_ENCODINGS:
        raise _unsupported(enc)
    dtype, ch = IMAGE_ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:
        raise InputError(f"Image.height/width is {h}x{w}; expected a non-empty image")
    row_bytes = w * ch * dtype.itemsize
    if step < row_bytes:
        raise InputError(f"Image.step is {step}; expected >= width*channels*bytes = {row_bytes} for {enc}")
    buf = _bytes_view(msg.data)
    need = step * h
    if buf.size < need:
        raise InputError(f"Image.data has {buf.size} bytes; expected step*height = {step}*{h} = {need} ({enc})")
    rows = buf[:need].reshape(h, step)
    if step != row_bytes:
        rows = np.ascontiguousarray(rows[:, :row_bytes])
    if dtype.itemsize > 1:
        big = bool(msg.is_bigendian)
        arr = rows.view(dtype.newbyteorder(">" if big else "<"))
        if big != _NATIVE_BIG:
            arr = arr.astype(dtype)
    else:
        arr = rows
    return arr.reshape(h, w, ch) if ch > 1 else arr.reshape(h, w)


def image_to_rgb(msg) -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB of an rgb8/bgr8/rgba8/bgra8/mono8 ``sensor_msgs/Image`` (alpha dropped)."""
    enc = str(msg.encoding)
    if enc not in _COLOUR_ENCODINGS:
        if enc in IMAGE_ENCODINGS:
            expected = ", ".join(_COLOUR_ENCODINGS)
            raise InputError(f"Image.encoding {enc!r} is not a colour encoding; expected one of {expected}")
        raise _unsupported(enc)
    arr = image_to_numpy(msg)
    if enc == "rgb8":
        return arr
    import cv2  # channel swaps in OpenCV: ~0.1 ms per VGA frame instead of ~2.7 ms in numpy

    code = {"bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB,
            "mono8": cv2.COLOR_GRAY2RGB}[enc]
    return cv2.cvtColor(np.ascontiguousarray(arr), code)


def numpy_to_image_fields(arr: np.ndarray, encoding: str) -> dict:
    """Fields of a ``sensor_msgs/Image`` holding ``arr``.

    Args:
        arr: ``(H, W, C)`` or ``(H, W)`` array matching ``encoding`` (uint8 for the 8-bit
            encodings, uint16 for mono16/16UC1, floating for 32FC1, cast to float32).
        encoding: one of :data:`IMAGE_ENCODINGS`.
    Returns:
        ``dict(height, width, encoding, is_bigendian, step, data: bytes)`` with no row padding,
        native byte order (``is_bigendian`` set accordingly).
    """
    if encoding not in IMAGE_ENCODINGS:
        raise _unsupported(encoding, "encoding")
    dtype, ch = IMAGE_ENCODINGS[encoding]
    a = np.asarray(arr)
    if ch == 1 and a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    want = (ch,) if ch > 1 else ()
    if a.ndim != 2 + len(want) or a.shape[2:] != want or a.shape[0] == 0 or a.shape[1] == 0:
        shape = "(H, W)" if ch == 1 else f"(H, W, {ch})"
        raise InputError(f"array for encoding {encoding!r} has shape {a.shape}; expected {shape}")
    if dtype.kind == "f":
        if a.dtype.kind != "f":
            raise InputError(f"array for encoding {encoding!r} has dtype {a.dtype}; expected a float dtype")
        a = a.astype(np.float32, copy=False)
    elif a.dtype != dtype and not (a.dtype == np.uint8 and dtype == np.uint16):
        raise InputError(f"array for encoding {encoding!r} has dtype {a.dtype}; expected {dtype}")
    a = np.ascontiguousarray(a, dtype=dtype)
    h, w = a.shape[:2]
    return {
        "height": int(h),
        "width": int(w),
        "encoding": encoding,
        "is_bigendian": int(_NATIVE_BIG and dtype.itemsize > 1),
        "step": int(w * ch * dtype.itemsize),
        "data": a.tobytes(),
    }


def fill_image_msg(msg, fields: dict):
    """Copy :func:`numpy_to_image_fields` output into an Image message (rclpy or rosbags); returns msg."""
    for k in ("height", "width", "encoding", "is_bigendian", "step"):
        setattr(msg, k, fields[k])
    _assign_bytes(msg, "data", fields["data"])
    return msg


# ---- sensor_msgs/CompressedImage ----------------------------------------------------------


def _compressed_codec(fmt: str, data: np.ndarray) -> str:
    f = fmt.lower()
    if "compresseddepth" in f:
        raise InputError(
            f"CompressedImage.format {fmt!r}: compressedDepth is not supported; expected jpeg or png "
            "(use the raw depth Image topic)"
        )
    if "png" in f:
        return "png"
    if "jpeg" in f or "jpg" in f:
        return "jpeg"
    # Empty/odd format: CompressedImage.msg says treat it as JPEG; trust the magic bytes.
    head = bytes(data[:8])
    if head == b"\x89PNG\r\n\x1a\n":
        return "png"
    if head[:3] == b"\xff\xd8\xff" or not head:
        return "jpeg"
    raise InputError(
        f"CompressedImage.format {fmt!r} is not supported and the data is neither jpeg nor png; expected jpeg or png"
    )


def compressed_to_numpy(msg) -> np.ndarray:
    """Decode a jpeg/png ``sensor_msgs/CompressedImage``.

    The ``format`` is an image_transport string (``"rgb8; jpeg compressed bgr8"``, ``"png"``, ...).
    Returns ``(H, W, 3)`` uint8 RGB for colour images (alpha dropped), ``(H, W)`` uint8 for mono8 and
    ``(H, W)`` uint16 for 16-bit PNG. Raises InputError for compressedDepth, other codecs and data
    that does not decode.
    """
    import cv2

    fmt = str(msg.format)
    buf = _bytes_view(msg.data)
    codec = _compressed_codec(fmt, buf)
    if buf.size == 0:
        raise InputError(f"CompressedImage.data is empty; expected a {codec} stream")
    img = cv2.imdecode(np.ascontiguousarray(buf), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"CompressedImage.data ({buf.size} bytes, format {fmt!r}) could not be decoded as {codec}")
    if img.ndim == 2:
        return img
    if img.dtype != np.uint8:
        raise InputError(
            f"CompressedImage ({fmt!r}) decodes to {img.shape[2]}-channel {img.dtype}; expected 8-bit colour"
        )
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)  # imdecode gives BGR whatever the original encoding


def encode_compressed(arr_rgb: np.ndarray, fmt: str = "jpeg", quality: int = 90) -> dict:
    """Encode an image for a ``sensor_msgs/CompressedImage``.

    Args:
        arr_rgb: ``(H, W, 3)`` uint8 RGB, ``(H, W)`` uint8 mono, or ``(H, W)`` uint16 (png only).
        fmt: ``"jpeg"`` or ``"png"``.
        quality: JPEG quality 1..100 (ignored for png).
    Returns:
        ``dict(format, data: bytes)``; ``format`` follows image_transport, e.g.
        ``"rgb8; jpeg compressed bgr8"`` or ``"mono8; png compressed "``.
    """
    import cv2

    if fmt not in ("jpeg", "png"):
        raise InputError(f"compressed format {fmt!r} is not supported; expected 'jpeg' or 'png'")
    a = np.asarray(arr_rgb)
    if a.ndim == 3 and a.shape[2] == 3 and a.dtype == np.uint8:
        src, target, img = "rgb8", "bgr8", cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2BGR)
    elif a.ndim == 2 and a.dtype == np.uint8:
        src, target, img = "mono8", "", np.ascontiguousarray(a)
    elif a.ndim == 2 and a.dtype == np.uint16 and fmt == "png":
        src, target, img = "mono16", "", np.ascontiguousarray(a)
    else:
        raise InputError(
            f"encode_compressed: array of shape {a.shape} and dtype {a.dtype} cannot be {fmt}-encoded; "
            "expected (H, W, 3) uint8 RGB, (H, W) uint8 or (H, W) uint16 (png)"
        )
    if fmt == "jpeg":
        ok, enc = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)])
    else:
        ok, enc = cv2.imencode(".png", img)
    if not ok:
        raise InputError(f"encode_compressed: OpenCV failed to encode a {a.shape} image as {fmt}")
    return {"format": f"{src}; {fmt} compressed {target}", "data": enc.tobytes()}
