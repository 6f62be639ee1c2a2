"""Builders of rosbags message objects (Jazzy typestore) for the topics SkyEye writes.

rosbags message classes are dataclasses without defaults, with numpy arrays for ``uint8[]``,
``int8[]`` and ``float64[N]`` fields; these builders fill every field. Pixel and grid payloads
come from :mod:`skyeye_ros.convert`, so bag and node messages are encoded identically.
Pass the result to :meth:`skyeye_ros.bag.BagWriter.write` with the matching ``MSGTYPE_*``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import R_to_quat, is_rigid, make_T, quat_to_R

from ..convert import encode_compressed, ns_to_sec_nanosec, numpy_to_image_fields
from .typestore import typestore

__all__ = [
    "MSGTYPE_IMAGE",
    "MSGTYPE_COMPRESSED_IMAGE",
    "MSGTYPE_CAMERA_INFO",
    "MSGTYPE_ODOMETRY",
    "MSGTYPE_TF",
    "MSGTYPE_OCCUPANCY_GRID",
    "time_msg",
    "header",
    "pose_msg",
    "transform_msg",
    "image_msg",
    "compressed_image_msg",
    "camera_info_msg",
    "odometry_msg",
    "tf_message",
    "occupancy_grid_msg",
]

MSGTYPE_IMAGE = "sensor_msgs/msg/Image"
MSGTYPE_COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
MSGTYPE_CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
MSGTYPE_ODOMETRY = "nav_msgs/msg/Odometry"
MSGTYPE_TF = "tf2_msgs/msg/TFMessage"
MSGTYPE_OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"


def _t(name: str):
    return typestore().types[name]


def time_msg(stamp_ns: int):
    """``builtin_interfaces/msg/Time`` of integer nanoseconds."""
    sec, nsec = ns_to_sec_nanosec(stamp_ns)
    return _t("builtin_interfaces/msg/Time")(sec=sec, nanosec=nsec)


def header(stamp_ns: int, frame_id: str):
    """``std_msgs/msg/Header``."""
    return _t("std_msgs/msg/Header")(stamp=time_msg(stamp_ns), frame_id=str(frame_id))


def _vec3(cls_name: str, v) -> object:
    x, y, z = (float(a) for a in np.asarray(v, dtype=np.float64).reshape(3))
    return _t(cls_name)(x=x, y=y, z=z)


def _quat_msg(R: np.ndarray):
    x, y, z, w = (float(a) for a in R_to_quat(R))
    return _t("geometry_msgs/msg/Quaternion")(x=x, y=y, z=z, w=w)


def _check_T(T: np.ndarray, what: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if not is_rigid(T):
        raise InputError(f"{what}: expected a rigid (4, 4) transform, got {T.tolist()}")
    return T


def pose_msg(T: np.ndarray):
    """``geometry_msgs/msg/Pose`` of a (4, 4) rigid transform."""
    T = _check_T(T, "pose")
    return _t("geometry_msgs/msg/Pose")(
        position=_vec3("geometry_msgs/msg/Point", T[:3, 3]), orientation=_quat_msg(T[:3, :3])
    )


def transform_msg(T: np.ndarray):
    """``geometry_msgs/msg/Transform`` of a (4, 4) rigid transform."""
    T = _check_T(T, "transform")
    return _t("geometry_msgs/msg/Transform")(
        translation=_vec3("geometry_msgs/msg/Vector3", T[:3, 3]), rotation=_quat_msg(T[:3, :3])
    )


def image_msg(arr: np.ndarray, encoding: str, stamp_ns: int, frame_id: str):
    """``sensor_msgs/msg/Image`` holding ``arr`` (see :func:`skyeye_ros.convert.numpy_to_image_fields`)."""
    f = numpy_to_image_fields(arr, encoding)
    return _t(MSGTYPE_IMAGE)(
        header=header(stamp_ns, frame_id),
        height=f["height"],
        width=f["width"],
        encoding=f["encoding"],
        is_bigendian=f["is_bigendian"],
        step=f["step"],
        data=np.frombuffer(f["data"], dtype=np.uint8),
    )


def compressed_image_msg(arr_rgb: np.ndarray, stamp_ns: int, frame_id: str, fmt: str = "jpeg", quality: int = 90):
    """``sensor_msgs/msg/CompressedImage`` of an ``(H, W, 3)`` uint8 RGB (or mono) image."""
    f = encode_compressed(arr_rgb, fmt=fmt, quality=quality)
    return _t(MSGTYPE_COMPRESSED_IMAGE)(
        header=header(stamp_ns, frame_id), format=f["format"], data=np.frombuffer(f["data"], dtype=np.uint8)
    )


def camera_info_msg(K: np.ndarray, width: int, height: int, stamp_ns: int, frame_id: str,
                    D: Sequence[float] | None = None):
    """``sensor_msgs/msg/CameraInfo`` of a monocular pinhole camera.

    ``K`` (3, 3) pixels of a ``width`` x ``height`` image; ``P = [K | 0]``, ``R = I``, plumb_bob
    distortion ``D`` (5 zeros when None), no binning, full-frame ROI.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"camera_info_msg: K must be (3, 3) with fx, fy > 0, got {K.tolist()}")
    d = np.zeros(5) if D is None else np.asarray(D, dtype=np.float64).reshape(-1)
    P = np.zeros((3, 4))
    P[:, :3] = K
    roi = _t("sensor_msgs/msg/RegionOfInterest")(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return _t(MSGTYPE_CAMERA_INFO)(
        header=header(stamp_ns, frame_id),
        height=int(height),
        width=int(width),
        distortion_model="plumb_bob" if d.size == 5 else "rational_polynomial" if d.size == 8 else "equidistant",
        d=d.copy(),
        k=K.reshape(9).copy(),
        r=np.eye(3).reshape(9),
        p=P.reshape(12),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def _twist(lin, ang):
    return _t("geometry_msgs/msg/Twist")(
        linear=_vec3("geometry_msgs/msg/Vector3", np.zeros(3) if lin is None else lin),
        angular=_vec3("geometry_msgs/msg/Vector3", np.zeros(3) if ang is None else ang),
    )


def odometry_msg(T_odom_base: np.ndarray, stamp_ns: int, frame_id: str = "odom", child_frame_id: str = "base_link",
                 twist_linear=None, twist_angular=None):
    """``nav_msgs/msg/Odometry``: pose ``T_odom_base`` in ``frame_id``, twist (m/s, rad/s) in ``child_frame_id``."""
    return _t(MSGTYPE_ODOMETRY)(
        header=header(stamp_ns, frame_id),
        child_frame_id=str(child_frame_id),
        pose=_t("geometry_msgs/msg/PoseWithCovariance")(pose=pose_msg(T_odom_base), covariance=np.zeros(36)),
        twist=_t("geometry_msgs/msg/TwistWithCovariance")(
            twist=_twist(twist_linear, twist_angular), covariance=np.zeros(36)
        ),
    )


def tf_message(transforms: Iterable[tuple[np.ndarray, str, str, int]]):
    """``tf2_msgs/msg/TFMessage`` from ``(T_parent_child (4, 4), parent, child, stamp_ns)`` tuples."""
    ts_cls = _t("geometry_msgs/msg/TransformStamped")
    items = [
        ts_cls(header=header(stamp_ns, parent), child_frame_id=str(child), transform=transform_msg(T))
        for T, parent, child, stamp_ns in transforms
    ]
    return _t(MSGTYPE_TF)(transforms=items)


def occupancy_grid_msg(fields: dict, stamp_ns: int, frame_id: str):
    """``nav_msgs/msg/OccupancyGrid`` from :func:`skyeye_ros.convert.bev_to_occupancy_fields` output.

    ``info.map_load_time`` = ``header.stamp`` = ``stamp_ns`` (the input image stamp).
    """
    T_frame_occgrid = make_T(
        quat_to_R(np.asarray(fields["origin_quat_xyzw"], dtype=np.float64)),
        np.asarray(fields["origin_xyz"], dtype=np.float64),
    )
    data = np.frombuffer(fields["data"], dtype=np.int8)
    if data.size != int(fields["width"]) * int(fields["height"]):
        raise InputError(f"occupancy fields: data has {data.size} cells; expected width*height")
    info = _t("nav_msgs/msg/MapMetaData")(
        map_load_time=time_msg(stamp_ns),
        resolution=float(fields["resolution"]),
        width=int(fields["width"]),
        height=int(fields["height"]),
        origin=pose_msg(T_frame_occgrid),
    )
    return _t(MSGTYPE_OCCUPANCY_GRID)(header=header(stamp_ns, frame_id), info=info, data=data)
