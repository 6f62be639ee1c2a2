"""ROS messages <-> numpy arrays, for rclpy and rosbags message objects alike.

Both message flavours have the same field names, so every function here only reads and writes
attributes. Never imports rclpy (nor any ROS message package). Byte fields are read with
``np.frombuffer`` (zero copy for ``bytes``, ``array.array`` and numpy arrays) and written as
``bytes`` (assigning an ndarray to an rclpy ``uint8[]`` costs ~80 ms per VGA frame).

* ``sensor_msgs/Image``: :func:`image_to_numpy`, :func:`image_to_rgb`, :func:`numpy_to_image_fields`.
* ``sensor_msgs/CompressedImage``: :func:`compressed_to_numpy`, :func:`encode_compressed`.
* ``sensor_msgs/CameraInfo``: :func:`camera_info_to_K`, :func:`camera_info_for_image`.
* ``nav_msgs/OccupancyGrid``: :func:`bev_to_occupancy_fields`, :func:`occupancy_to_bev`
  (DESIGN.md section 4 encoding; see docs/ros_io.md).
* Poses: :func:`pose_to_T`, :func:`transform_to_T`, :func:`stamp_to_ns`.
"""

from __future__ import annotations

import sys

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import R_to_quat, T_cam_occgrid, make_T, occupancy_to_tensor, quat_to_R, tensor_to_occupancy
from skyeye_core.geometry.grid import GridSpec

__all__ = [
    "IMAGE_ENCODINGS",
    "image_to_numpy",
    "image_to_rgb",
    "numpy_to_image_fields",
    "fill_image_msg",
    "compressed_to_numpy",
    "encode_compressed",
    "camera_info_to_K",
    "camera_info_for_image",
    "check_image_size",
    "bev_to_occupancy_fields",
    "occupancy_to_bev",
    "fill_occupancy_msg",
    "pose_to_T",
    "transform_to_T",
    "stamp_to_ns",
    "ns_to_sec_nanosec",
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


def _bytes_view(data, dtype=np.uint8) -> np.ndarray:
    """1-D view of a message byte field (bytes, bytearray, array.array, ndarray or list)."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(dtype) if data.dtype.itemsize == 1 else data.astype(dtype)
    try:
        return np.frombuffer(memoryview(data).cast("B"), dtype=dtype)
    except TypeError:
        return np.asarray(data, dtype=dtype)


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
            raise InputError(f"Image.encoding {enc!r} is not a colour encoding; expected one of {', '.join(_COLOUR_ENCODINGS)}")
        raise _unsupported(enc)
    arr = image_to_numpy(msg)
    if enc == "rgb8":
        return arr
    if enc == "bgr8":
        return np.ascontiguousarray(arr[..., ::-1])
    if enc == "rgba8":
        return np.ascontiguousarray(arr[..., :3])
    if enc == "bgra8":
        return np.ascontiguousarray(arr[..., 2::-1])
    return np.repeat(arr[..., None], 3, axis=2)  # mono8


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


def _assign_bytes(msg, name: str, data: bytes, dtype=np.uint8) -> None:
    """Set a byte field: bytes for rclpy, a numpy array where the object holds one (rosbags)."""
    if isinstance(getattr(msg, name, None), np.ndarray):
        setattr(msg, name, np.frombuffer(data, dtype=dtype).copy())
    else:
        setattr(msg, name, data)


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
    raise InputError(f"CompressedImage.format {fmt!r} is not supported and the data is neither jpeg nor png; expected jpeg or png")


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
        raise InputError(f"CompressedImage ({fmt!r}) decodes to {img.shape[2]}-channel {img.dtype}; expected 8-bit colour")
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


# ---- sensor_msgs/CameraInfo ----------------------------------------------------------------


def camera_info_to_K(msg, rectified: bool = True) -> tuple[np.ndarray, tuple[int, int]]:
    """Intrinsics of the image a ``sensor_msgs/CameraInfo`` describes.

    Args:
        msg: the CameraInfo.
        rectified: True for a rectified image (uses ``P[:3, :3]``), False for the raw image
            (uses ``K``; distortion ``D`` is not applied here).
    Returns:
        ``(K (3, 3) float64, (W, H))`` of the image as published: ROI crop and binning applied
        like image_geometry (``fx /= bx``, ``cx = (cx - roi.x_offset) / bx``, same for y;
        binning 0 means 1; an ROI of zero width or height means the full frame).
    Raises:
        InputError: ``K[0] == 0`` (uncalibrated), ``P[0] == 0`` for rectified, a bad size.
    """
    k = np.asarray(msg.k, dtype=np.float64).reshape(-1)
    if k.size != 9:
        raise InputError(f"CameraInfo.k has {k.size} values; expected 9")
    if k[0] == 0:
        raise InputError("CameraInfo.k[0] (fx) is 0: the camera is uncalibrated; expected a calibrated CameraInfo")
    if rectified:
        p = np.asarray(msg.p, dtype=np.float64).reshape(-1)
        if p.size != 12:
            raise InputError(f"CameraInfo.p has {p.size} values; expected 12")
        if p[0] == 0:
            raise InputError("CameraInfo.p[0] (fx') is 0: no rectified projection; expected P, or use rectified=False for K")
        K = p.reshape(3, 4)[:, :3].copy()
    else:
        K = k.reshape(3, 3).copy()
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        which = "p" if rectified else "k"
        raise InputError(f"CameraInfo.{which}: fx, fy must be finite and > 0, got {K[0, 0]}, {K[1, 1]}")
    W, H = int(msg.width), int(msg.height)
    if W <= 0 or H <= 0:
        raise InputError(f"CameraInfo.width/height is {W}x{H}; expected a positive image size")
    bx = int(msg.binning_x) or 1
    by = int(msg.binning_y) or 1
    roi = msg.roi
    if int(roi.width) > 0 and int(roi.height) > 0:
        x0, y0, W, H = int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height)
        K[0, 2] -= x0
        K[1, 2] -= y0
    K[0, :] /= bx
    K[1, :] /= by
    return K, (W // bx, H // by)


def check_image_size(info_wh: tuple[int, int], image_wh: tuple[int, int], what: str = "CameraInfo") -> None:
    """Raise InputError when an image of ``image_wh`` (W, H) disagrees with its CameraInfo size."""
    if tuple(int(v) for v in info_wh) != tuple(int(v) for v in image_wh):
        raise InputError(
            f"{what}.width/height (after binning/ROI) is {info_wh[0]}x{info_wh[1]} but the image is "
            f"{image_wh[0]}x{image_wh[1]}; expected the same size"
        )


def camera_info_for_image(msg, image_wh: tuple[int, int], rectified: bool = True) -> np.ndarray:
    """:func:`camera_info_to_K` plus a check that the image size ``image_wh`` (W, H) agrees; returns K (3, 3)."""
    K, wh = camera_info_to_K(msg, rectified=rectified)
    check_image_size(wh, image_wh)
    return K


# ---- nav_msgs/OccupancyGrid ----------------------------------------------------------------


def _to_int8(bev: np.ndarray) -> np.ndarray:
    a = np.asarray(bev)
    if a.dtype == np.int8:
        return a
    if a.dtype == np.uint8:
        bad = (a > 127) & (a != 255)
        if bad.any():
            raise InputError(f"BEV values must be 0..127 or 255 (unknown); found {int(a[bad][0])}")
        return a.view(np.int8)
    if a.dtype.kind not in "iu":
        raise InputError(f"BEV array has dtype {a.dtype}; expected integer class ids")
    if a.size and (a.min() < -1 or a.max() > 127):
        raise InputError(f"BEV values must lie in -1..127 (-1 unknown); found {int(a.min())}..{int(a.max())}")
    return a.astype(np.int8)


def bev_to_occupancy_fields(bev_zx: np.ndarray, grid: GridSpec, T_frame_cam: np.ndarray | None = None,
                            camera_height_m: float | None = None) -> dict:
    """OccupancyGrid fields for a BEV map in the tensor view (DESIGN.md section 4).

    Args:
        bev_zx: ``(Z, X)`` tensor view (z = 0 nearest, x = 0 left), class ids or 0..100 costs;
            int8 with -1 unknown, or uint8 with 255 unknown (becomes -1).
        grid: the GridSpec whose ``bev_shape_zx`` the map has.
        T_frame_cam: (4, 4) pose of the camera (the grid's camera-axes frame) in the frame the grid
            is published in; identity (None) publishes in the optical frame, ``T_base_cam`` in base_link.
        camera_height_m: height of the camera above the ground plane, metres (required).
    Returns:
        ``dict(resolution, width (= Z), height (= X), origin_xyz (3,), origin_quat_xyzw (4,),
        T_frame_occgrid (4, 4), data: bytes)``: cell (0, 0) is the near-right corner on the ground.
    """
    if camera_height_m is None:
        raise InputError("bev_to_occupancy_fields: camera_height_m is required (camera height above the ground, m)")
    a = np.asarray(bev_zx)
    if a.shape != grid.bev_shape_zx:
        raise InputError(f"BEV array has shape {a.shape}; expected the grid's (Z, X) = {grid.bev_shape_zx}")
    occ = tensor_to_occupancy(_to_int8(a))  # (rows = X, cols = Z)
    T = T_cam_occgrid(grid, float(camera_height_m))
    if T_frame_cam is not None:
        T = np.asarray(T_frame_cam, dtype=np.float64) @ T
    return {
        "resolution": float(grid.bev_cell_m),
        "width": int(occ.shape[1]),
        "height": int(occ.shape[0]),
        "origin_xyz": T[:3, 3].copy(),
        "origin_quat_xyzw": R_to_quat(T[:3, :3]),
        "T_frame_occgrid": T,
        "data": occ.tobytes(),
    }


def occupancy_to_bev(msg) -> tuple[np.ndarray, dict]:
    """BEV tensor view of a ``nav_msgs/OccupancyGrid``.

    Returns:
        ``(bev_zx int8 (Z = info.width, X = info.height), info)`` with -1 unknown, and
        ``info = dict(resolution, width, height, origin_xyz, origin_quat_xyzw, T_frame_occgrid,
        frame_id, stamp_ns)``.
    """
    inf = msg.info
    w, h = int(inf.width), int(inf.height)
    data = _bytes_view(msg.data, np.int8)
    if data.size != w * h:
        raise InputError(f"OccupancyGrid.data has {data.size} cells; expected info.width*info.height = {w}*{h} = {w * h}")
    bev = occupancy_to_tensor(data.reshape(h, w))
    T = pose_to_T(inf.origin)
    info = {
        "resolution": float(inf.resolution),
        "width": w,
        "height": h,
        "origin_xyz": T[:3, 3].copy(),
        "origin_quat_xyzw": R_to_quat(T[:3, :3]),
        "T_frame_occgrid": T,
        "frame_id": str(msg.header.frame_id),
        "stamp_ns": stamp_to_ns(msg.header.stamp),
    }
    return bev, info


def fill_occupancy_msg(msg, fields: dict):
    """Copy :func:`bev_to_occupancy_fields` output into an OccupancyGrid (rclpy or rosbags); returns msg.

    Header and ``info.map_load_time`` are left to the caller (use the input image stamp).
    """
    inf = msg.info
    inf.resolution = float(fields["resolution"])
    inf.width = int(fields["width"])
    inf.height = int(fields["height"])
    p, q = inf.origin.position, inf.origin.orientation
    p.x, p.y, p.z = (float(v) for v in fields["origin_xyz"])
    q.x, q.y, q.z, q.w = (float(v) for v in fields["origin_quat_xyzw"])
    _assign_bytes(msg, "data", fields["data"], np.int8)
    return msg


# ---- poses and stamps ----------------------------------------------------------------------


def _quat(q) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], dtype=np.float64)


def pose_to_T(pose) -> np.ndarray:
    """(4, 4) transform of a ``geometry_msgs/Pose`` (position + orientation)."""
    try:
        R = quat_to_R(_quat(pose.orientation))
    except ValueError as exc:
        raise InputError(f"Pose.orientation: {exc}") from None
    return make_T(R, [pose.position.x, pose.position.y, pose.position.z])


def transform_to_T(transform) -> np.ndarray:
    """(4, 4) ``T_parent_child`` of a ``geometry_msgs/Transform`` (translation + rotation)."""
    try:
        R = quat_to_R(_quat(transform.rotation))
    except ValueError as exc:
        raise InputError(f"Transform.rotation: {exc}") from None
    t = transform.translation
    return make_T(R, [t.x, t.y, t.z])


def stamp_to_ns(stamp) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_sec_nanosec(stamp_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of integer nanoseconds (nanosec in [0, 1e9))."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return int(sec), int(nsec)
