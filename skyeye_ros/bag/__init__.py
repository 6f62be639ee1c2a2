"""rosbag2 / ROS 1 bag reading and writing with rosbags (never imports rclpy).

* :func:`typestore`: the Jazzy typestore.
* :class:`BagWriter`: MCAP + zstd chunk compression, rosbag2 version 9, atomic rename on close.
* :class:`BagReader`: one or more bags as one stream; :func:`header_stamp_ns`.
* :class:`TopicMap`, :func:`load_topic_map`: which topic plays which role.
* :mod:`.messages`: builders of rosbags message objects; :mod:`.tf`: static transforms.
* :func:`bag_info`: the summary ``skyeye info`` prints.
"""

from . import messages
from .info import bag_info
from .reader import BagReader, TopicInfo, header_stamp_ns, resolve_bag_path
from .tf import lookup_transform, static_transforms
from .topics import ROLE_MSGTYPES, ROLES, TopicMap, default_topic_map_path, load_topic_map
from .typestore import typestore
from .writer import BagWriter

__all__ = [
    "typestore",
    "messages",
    "BagWriter",
    "BagReader",
    "TopicInfo",
    "header_stamp_ns",
    "resolve_bag_path",
    "TopicMap",
    "ROLES",
    "ROLE_MSGTYPES",
    "load_topic_map",
    "default_topic_map_path",
    "static_transforms",
    "lookup_transform",
    "bag_info",
]
