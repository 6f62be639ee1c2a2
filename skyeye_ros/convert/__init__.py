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

from .camera_info import camera_info_for_image, camera_info_to_K, check_image_size
from .image import (
    IMAGE_ENCODINGS,
    compressed_to_numpy,
    encode_compressed,
    fill_image_msg,
    image_to_numpy,
    image_to_rgb,
    numpy_to_image_fields,
)
from .occupancy import bev_to_occupancy_fields, fill_occupancy_msg, occupancy_to_bev
from .poses import ns_to_sec_nanosec, pose_to_T, stamp_to_ns, transform_to_T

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

